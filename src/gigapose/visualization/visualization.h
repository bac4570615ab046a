#pragma once

// The picture of one estimate, showing what the paper's qualitative figures show, left to right:
//   1. the input image with the detection (segmentation overlay and box);
//   2. the query crop and the nearest template crop side by side, with the 2D-2D patch correspondences of the
//      top hypothesis (green: RANSAC inliers, red: outliers);
//   3. the template contour aligned by the RANSAC similarity M, over the query crop;
//   4. the final pose: the mesh silhouette contour rendered at the estimated pose (and the ground truth, if
//      given) over the input image.

#include <opencv2/core.hpp>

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

}  // namespace gigapose
