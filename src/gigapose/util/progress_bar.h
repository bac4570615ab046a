#pragma once

// A progress bar with rate and ETA on stderr, for long work (rendering, onboarding, datasets).
// On a terminal it redraws one line; otherwise (CI logs) it prints a line every 10 %.
//
//   ProgressBar bar("rendering templates", 162);
//   for (...) { ...; bar.Tick(); }
//   bar.Finish();

#include <chrono>
#include <string>

namespace gigapose {

class ProgressBar {
 public:
  ProgressBar(std::string label, int total, bool enabled = true);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  // Advances by `n` steps; `suffix` is shown after the counters (e.g. "loss 0.42").
  void Tick(int n = 1, const std::string& suffix = "");
  // Prints the final line (idempotent).
  void Finish();

  int done() const { return done_; }

 private:
  void Draw(bool final_line);

  std::string label_;
  int total_;
  int done_ = 0;
  bool enabled_;
  bool is_tty_;
  bool finished_ = false;
  int last_decile_ = -1;
  std::string suffix_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

// "1m23s", "4.2s" style durations for messages.
std::string FormatDuration(double seconds);

}  // namespace gigapose
