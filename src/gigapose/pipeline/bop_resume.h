#pragma once

// The resumable outputs of RunBopInference (bop_inference.h): rows are appended image by image to the results CSV,
// its MultiHypothesis CSV and the hypotheses side file, then "<csv>.progress" records the image; a rerun keeps the
// rows of the complete images and redoes the rest. Internal to the pipeline layer.

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "gigapose/bop/results_csv.h"

namespace gigapose {

using BopImageKey = std::pair<int, int>;  // (scene_id, im_id)

// The complete lines of `path` ("" if the file does not exist); sets `had_partial` if the last line has no newline.
std::string ReadCompleteLines(const std::string& path, bool* had_partial);

// Appends `text` to `path` and flushes; throws naming the path.
void AppendText(const std::string& path, const std::string& text);

// "<out>.progress": the last image completed (rows of both CSVs appended and flushed), as "scene_id im_id".
std::string ProgressPath(const std::string& csv_path);
std::optional<BopImageKey> ReadProgress(const std::string& path);

// Resume state: rows of the images already complete, kept and rewritten; `complete` tells the images to skip.
struct ResumeState {
  std::vector<BopEstimate> rows, multi_rows;
  std::optional<BopImageKey> before;    // images < before are complete
  std::optional<BopImageKey> up_to;     // images <= up_to are complete
  int dropped = 0;
  bool Complete(const BopImageKey& key) const { return (before && key < *before) || (up_to && key <= *up_to); }
};

// An image is complete if it is before the last image found in the CSV, or if it is at most the image recorded in
// the progress file while the CSV ends with a complete line (the rows are appended before the progress is
// recorded, so a crash in between redoes that image). Throws if `csv_path` is not a results CSV or `multi_path`
// not a MultiHypothesis CSV.
ResumeState PrepareResume(const std::string& csv_path, const std::string& multi_path);

// The side file's lines of the complete images (its first two fields are scene_id, im_id), after `header`.
std::string CompleteHypothesisLines(const std::string& path, const ResumeState& resume, const std::string& header);

}  // namespace gigapose
