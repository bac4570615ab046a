#pragma once

// CNOS / BOP default detections (a JSON list, as written by CNOS and shipped by BOP'23/24):
//   {"scene_id": int, "image_id": int, "category_id": int (= obj_id), "bbox": [x, y, w, h] (px),
//    "score": float, "time": float (s), "segmentation": {"size": [h, w], "counts": RLE}}
// The segmentation is COCO run-length encoding exactly as pycocotools: runs over the mask in
// column-major (Fortran) order, starting with a run of zeros; `counts` is either a list of integers
// (uncompressed RLE) or the compressed string form (rleToString / rleFrString).

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace gigapose {

struct CocoRle {
  int height = 0, width = 0;
  std::vector<uint32_t> counts;  // alternating runs, zeros first, column-major
};

// Mask (CV_8U, nonzero = foreground) -> RLE, and back (CV_8U 0/1). Throws if the runs do not sum to h*w.
CocoRle EncodeRle(const cv::Mat& mask);
cv::Mat DecodeRle(const CocoRle& rle);
// The compressed string form of pycocotools (LEB128-like, 6 bits per char, offset 48, deltas from counts[i-2]).
std::string RleCountsToString(const std::vector<uint32_t>& counts);
// Throws naming `context` on malformed strings.
std::vector<uint32_t> RleCountsFromString(const std::string& text, const std::string& context = "RLE");
// Foreground pixel count without decoding.
int64_t RleArea(const CocoRle& rle);

struct BopDetection {
  int scene_id = 0, image_id = 0, category_id = 0;  // category_id = BOP obj_id
  Eigen::Vector4d bbox = Eigen::Vector4d::Zero();   // x, y, w, h (px)
  double score = 0;
  double time = -1;  // seconds (the detector's time for the image), -1 if absent
  bool has_segmentation = false;
  CocoRle segmentation;
  int index = 0;  // entry index in the file
};

struct DetectionsReadReport {
  std::vector<BopDetection> detections;  // file order (detections with an empty mask included)
  std::vector<std::string> warnings;  // e.g. "'file' entry 12 (scene 2, image 3, obj 5): empty segmentation mask"
  int empty_masks = 0;
};

// Throws gigapose::Error naming the file and entry on malformed entries.
DetectionsReadReport ReadDetections(const std::string& path);
void WriteDetections(const std::string& path, const std::vector<BopDetection>& detections, bool compressed_rle = true);

}  // namespace gigapose
