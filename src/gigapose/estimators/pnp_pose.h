#pragma once

// 3D-to-2D pose from template depth with EPnP inside RANSAC (the paper's ablation; off by default).
//
// For each correspondence (template-crop pixel p, query-crop pixel q):
//   template full-image pixel  p_T = inv(M_T) p            (M_T: template crop_from_image)
//   depth z = template_depth(floor(p_T.y), floor(p_T.x))  (mm along the optical axis; 0 = no depth -> skipped)
//   X_obj = inv(T_T) (z * inv(K_T) [p_T; 1])              (T_T: template cam_from_obj, mm)
//   query full-image pixel     q_Q = inv(M_Q) q            (M_Q: query crop_from_image)
// then cv::solvePnPRansac(X_obj, q_Q, K_Q, no distortion, SOLVEPNP_EPNP). The inlier radius is given in
// query-crop pixels (like the 2D RANSAC) and converted to full-image pixels by dividing by the crop scale.
// Patch-level inputs use pixel = patch * patch_size (top-left corner, as the reference RANSAC).
// OpenCV's RANSAC uses a fixed-seed RNG, so results are deterministic. Torch-free.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "gigapose/estimators/ransac.h"
#include "gigapose/geometry/rigid3.h"

namespace gigapose {

struct PnpOptions {
  double reprojection_error = 14;  // inlier radius in query-crop pixels (same as RansacOptions.pixel_threshold)
  int patch_size = 14;             // patch -> crop pixel factor
  int iterations = 1000;           // cv::solvePnPRansac iterationsCount
  double confidence = 0.999;       // cv::solvePnPRansac confidence
  int min_points = 6;              // fewer 3D-2D pairs with depth -> failed (EPnP RANSAC samples 5 + validation)
  void Check() const;
};

struct PnpReport {
  Rigid3d cam_from_obj;            // query pose (mm); identity when failed without a solution
  int num_correspondences = 0;     // inputs
  int num_with_depth = 0;          // 3D-2D pairs built
  int num_inliers = 0;
  bool failed = false;
  std::string reason;
  std::vector<int> inlier_indices;  // indices into the input correspondences
};

struct TemplateDepthView {
  cv::Mat depth;                          // full template image depth, CV_32F (mm) or CV_16U (mm)
  Rigid3d cam_from_obj;                   // template pose T_T (mm)
  Eigen::Matrix3d crop_from_image = Eigen::Matrix3d::Identity();  // M_T
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();                // K_T
};

// template_crop_px[i] <-> query_crop_px[i], crop pixels.
PnpReport EstimatePosePnpFromPixels(const std::vector<Eigen::Vector2d>& template_crop_px,
                                    const std::vector<Eigen::Vector2d>& query_crop_px,
                                    const TemplateDepthView& tmpl, const Eigen::Matrix3d& query_crop_from_image,
                                    const Eigen::Matrix3d& query_K, const PnpOptions& options = {});

// Patch correspondences (their predictions are not used); inlier_indices index `matches`.
PnpReport EstimatePosePnp(const std::vector<PatchMatch>& matches, const TemplateDepthView& tmpl,
                          const Eigen::Matrix3d& query_crop_from_image, const Eigen::Matrix3d& query_K,
                          const PnpOptions& options = {});

}  // namespace gigapose
