// Resumable outputs of RunBopInference (bop_resume.h).
#include "gigapose/pipeline/bop_resume.h"

#include <cstdio>
#include <fstream>
#include <sstream>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {
namespace {
using ImageKey = BopImageKey;
}  // namespace

// The complete lines of `path` ("" if the file does not exist); sets `had_partial` if the last line has no newline.
std::string ReadCompleteLines(const std::string& path, bool* had_partial) {
  *had_partial = false;
  if (!FileExists(path)) return "";
  std::string text = ReadTextFile(path);
  if (!text.empty() && text.back() != '\n') {
    *had_partial = true;
    const size_t newline = text.find_last_of('\n');
    text = newline == std::string::npos ? "" : text.substr(0, newline + 1);
  }
  return text;
}

void AppendText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::app | std::ios::binary);
  GP_CHECK(out.good()) << "cannot open '" << path << "' for appending";
  out << text;
  out.flush();
  GP_CHECK(out.good()) << "writing '" << path << "' failed";
}

// "<out>.progress": the last image completed (rows of both CSVs appended and flushed), as "scene_id im_id".
std::string ProgressPath(const std::string& csv_path) { return csv_path + ".progress"; }

std::optional<ImageKey> ReadProgress(const std::string& path) {
  if (!FileExists(path)) return std::nullopt;
  int scene_id = 0, im_id = 0;
  if (std::sscanf(ReadTextFile(path).c_str(), "%d %d", &scene_id, &im_id) != 2) return std::nullopt;
  return ImageKey(scene_id, im_id);
}

// An image is complete if it is before the last image found in the CSV, or if it is at most the image recorded in
// the progress file while the CSV ends with a complete line (the rows are appended before the progress is
// recorded, so a crash in between redoes that image).
ResumeState PrepareResume(const std::string& csv_path, const std::string& multi_path) {
  ResumeState state;
  bool partial = false, multi_partial = false;
  const std::string text = ReadCompleteLines(csv_path, &partial);
  BopResults results, multi;
  if (!text.empty()) results = ParseBopResults(text, csv_path);  // refuses to overwrite what is not a results CSV
  if (!FileExists(csv_path) || !FileExists(multi_path)) {  // start from scratch
    state.dropped = static_cast<int>(results.estimates.size());
    return state;
  }
  const std::string multi_text = ReadCompleteLines(multi_path, &multi_partial);
  if (!multi_text.empty()) multi = ParseBopResults(multi_text, multi_path);
  GP_CHECK(multi.estimates.empty() || multi.has_instance_id)
      << "'" << multi_path << "' exists but is not a MultiHypothesis CSV (no instance_id column)";
  const std::optional<ImageKey> progress = ReadProgress(ProgressPath(csv_path));
  std::optional<ImageKey> last;
  if (!results.estimates.empty()) last = ImageKey(results.estimates.back().scene_id, results.estimates.back().im_id);
  if (last) state.before = *last;
  if (!partial && progress && (!last || *progress >= *last)) state.up_to = *progress;
  for (const BopEstimate& e : results.estimates) {
    if (state.Complete({e.scene_id, e.im_id})) state.rows.push_back(e);
  }
  for (const BopEstimate& e : multi.estimates) {
    if (state.Complete({e.scene_id, e.im_id})) state.multi_rows.push_back(e);
  }
  state.dropped = static_cast<int>(results.estimates.size() - state.rows.size()) + (partial ? 1 : 0);
  return state;
}

// The side file's lines of the complete images (its first two fields are scene_id, im_id).
std::string CompleteHypothesisLines(const std::string& path, const ResumeState& resume, const std::string& header) {
  bool partial = false;
  std::istringstream in(ReadCompleteLines(path, &partial));
  std::string out = header, line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    int scene_id = 0, im_id = 0;
    if (std::sscanf(line.c_str(), "%d,%d", &scene_id, &im_id) == 2 && resume.Complete({scene_id, im_id})) {
      out += line + "\n";
    }
  }
  return out;
}

}  // namespace gigapose
