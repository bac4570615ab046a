#include "gigapose/util/progress_bar.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace gigapose {

std::string FormatDuration(double seconds) {
  char buffer[64];
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  if (seconds < 60) {
    std::snprintf(buffer, sizeof(buffer), "%.1fs", seconds);
  } else if (seconds < 3600) {
    std::snprintf(buffer, sizeof(buffer), "%dm%02ds", static_cast<int>(seconds) / 60, static_cast<int>(seconds) % 60);
  } else {
    std::snprintf(buffer, sizeof(buffer), "%dh%02dm", static_cast<int>(seconds) / 3600,
                  (static_cast<int>(seconds) % 3600) / 60);
  }
  return buffer;
}

ProgressBar::ProgressBar(std::string label, int total, bool enabled)
    : label_(std::move(label)),
      total_(std::max(total, 1)),
      enabled_(enabled),
      is_tty_(isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

ProgressBar::~ProgressBar() {
  if (done_ > 0) Finish();
}

void ProgressBar::Tick(int n, const std::string& suffix) {
  done_ = std::min(done_ + n, total_);
  suffix_ = suffix;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (is_tty_) {
    if (done_ == total_ || now - last_draw_ > std::chrono::milliseconds(100)) Draw(false);
  } else {
    const int decile = (10 * done_) / total_;
    if (decile != last_decile_) {
      last_decile_ = decile;
      Draw(false);
    }
  }
  last_draw_ = now;
}

void ProgressBar::Finish() {
  if (finished_) return;
  finished_ = true;
  if (enabled_) Draw(true);
}

void ProgressBar::Draw(bool final_line) {
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = elapsed > 0 ? done_ / elapsed : 0.0;
  const double eta = rate > 0 ? (total_ - done_) / rate : -1.0;
  const int width = 30;
  const int filled = (width * done_) / total_;
  std::string bar(filled, '#');
  bar.resize(width, '.');
  char line[512];
  std::snprintf(line, sizeof(line), "%s [%s] %d/%d %.1f/s elapsed %s ETA %s %s", label_.c_str(), bar.c_str(), done_,
                total_, rate, FormatDuration(elapsed).c_str(), final_line ? "0s" : FormatDuration(eta).c_str(),
                suffix_.c_str());
  if (is_tty_) {
    std::fprintf(stderr, "\r%s\033[K%s", line, final_line ? "\n" : "");
  } else if (!final_line || last_decile_ != 10) {
    std::fprintf(stderr, "%s\n", line);
  }
  std::fflush(stderr);
}

}  // namespace gigapose
