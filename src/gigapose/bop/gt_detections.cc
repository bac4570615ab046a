#include "gigapose/bop/gt_detections.h"

#include <set>

#include <opencv2/imgproc.hpp>

namespace gigapose {

std::vector<BopDetection> DetectionsFromGroundTruth(const BopDataset& dataset, const std::vector<BopTarget>& targets,
                                                    double min_visible_fraction) {
  std::set<std::pair<int, int>> images;
  for (const BopTarget& t : targets) images.insert({t.scene_id, t.im_id});
  if (targets.empty()) {
    for (int scene_id : dataset.SceneIds()) {
      for (const auto& [im_id, unused] : dataset.SceneGt(scene_id)) images.insert({scene_id, im_id});
    }
  }
  std::vector<BopDetection> detections;
  for (const auto& [scene_id, im_id] : images) {
    const std::vector<BopGtInstance>& gt = dataset.ImageGt(scene_id, im_id);
    const std::vector<BopGtInfo>& info = dataset.ImageGtInfo(scene_id, im_id);
    for (size_t gt_id = 0; gt_id < gt.size(); ++gt_id) {
      if (gt_id < info.size() && info[gt_id].visib_fract >= 0 && info[gt_id].visib_fract <= min_visible_fraction) {
        continue;
      }
      const cv::Mat mask = dataset.ReadMask(scene_id, im_id, static_cast<int>(gt_id), /*visib=*/true);
      if (cv::countNonZero(mask) == 0) continue;
      const cv::Rect box = cv::boundingRect(mask);
      BopDetection d;
      d.scene_id = scene_id;
      d.image_id = im_id;
      d.category_id = gt[gt_id].obj_id;
      d.bbox = Eigen::Vector4d(box.x, box.y, box.width, box.height);
      d.score = 1.0;
      d.time = 0.0;
      d.has_segmentation = true;
      d.segmentation = EncodeRle(mask);
      detections.push_back(d);
    }
  }
  return detections;
}

}  // namespace gigapose
