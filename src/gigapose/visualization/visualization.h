#pragma once

// The picture of one estimate, showing what the paper's qualitative figures show, left to right:
//   1. the input image with the detection (segmentation overlay and box);
//   2. the query crop and the nearest template crop side by side, with the 2D-2D patch correspondences of the
//      top hypothesis (green: RANSAC inliers, red: outliers);
//   3. the template contour aligned by the RANSAC similarity M, over the query crop;
//   4. the final pose: the mesh silhouette contour rendered at the estimated pose (and the ground truth, if
//      given) over the input image.

#include <string>

#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/mesh/triangle_mesh.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/template_bank.h"

namespace gigapose {

struct VisualizationInputs {
  cv::Mat rgb;             // H x W CV_8UC3 RGB query image
  cv::Mat detection_mask;  // H x W CV_8U (non-zero = object), may be empty
  cv::Mat pose_mask;       // H x W CV_8U silhouette of the mesh at the estimated pose, may be empty
  cv::Mat gt_mask;         // H x W CV_8U silhouette at the ground-truth pose, may be empty
};

// Returns an RGB CV_8UC3 panel. `hypothesis` indexes report.hypotheses (0 = the prediction).
cv::Mat DrawEstimate(const VisualizationInputs& inputs, const EstimateReport& report, const TemplateBank& bank,
                     int hypothesis = 0);

// DrawEstimate of the top hypothesis with the pose contours: with `mesh` (mm), its silhouettes rendered with
// `camera` (the query camera) at report.hypotheses[0] and, with `gt`, at the ground-truth pose. `rgb` H x W CV_8UC3
// RGB, `detection_mask` H x W CV_8U (may be empty).
cv::Mat DrawEstimateWithMesh(const cv::Mat& rgb, const cv::Mat& detection_mask, const EstimateReport& report,
                             const TemplateBank& bank, const TriangleMesh* mesh, const CameraIntrinsics& camera,
                             const Rigid3d* gt = nullptr);

// The bank's template crops (RGBA, alpha = the 224 crop mask) as a contact sheet PNG at `path`
// (render/template_renderer.h WriteContactSheet); nothing is written for a bank without crops.
void WriteTemplateContactSheet(const std::string& path, const TemplateBank& bank);

}  // namespace gigapose
