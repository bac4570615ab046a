// ReadInferenceDetections: kept apart from bop_inference.cc because bop/detections.h and pipeline/pose_estimator.h
// both declare gigapose::Detection.
#include "gigapose/bop/detections.h"
#include "gigapose/pipeline/bop_inference.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

InferenceDetections ReadInferenceDetections(const std::string& path) {
  GP_CHECK(FileExists(path)) << "detections file '" << path << "' does not exist";
  DetectionsReadReport read = ReadDetections(path);
  InferenceDetections out;
  out.warnings = read.warnings;
  for (const Detection& d : read.detections) {
    if (!d.has_segmentation || RleArea(d.segmentation) == 0) {
      ++out.empty_masks;
      if (!d.has_segmentation) {
        out.warnings.push_back("'" + path + "' entry " + std::to_string(d.index) + " (scene " +
                               std::to_string(d.scene_id) + ", image " + std::to_string(d.image_id) + ", obj " +
                               std::to_string(d.category_id) + "): no segmentation mask");
      }
      continue;
    }
    InferenceDetection det;
    det.scene_id = d.scene_id;
    det.im_id = d.image_id;
    det.obj_id = d.category_id;
    det.index = d.index;
    det.score = d.score;
    det.time = d.time;
    det.box_xywh = cv::Rect2d(d.bbox[0], d.bbox[1], d.bbox[2], d.bbox[3]);
    det.mask = DecodeRle(d.segmentation);
    out.detections.push_back(std::move(det));
  }
  return out;
}

}  // namespace gigapose
