#pragma once

// A render-free check of a coarse hypothesis's 2D alignment: the template's silhouette, carried into the query
// crop by the hypothesis's similarity M (template crop -> query crop, the RANSAC winner's), against the query's
// mask. A hypothesis whose in-plane angle, scale or view is wrong puts the template's outline elsewhere than the
// query's. Not in the reference, which ranks the hypotheses by inliers / 256 alone (docs/REFERENCE.md §7).
// eval-model reports it per hypothesis (hypotheses.csv). As a ranking of the shipped model's hypotheses it picked
// worse poses than the inliers (docs/MODEL.md "Session 21"), so the estimator does not use it. Torch-free.

#include <cstdint>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace gigapose {

// IoU in [0, 1] of `template_mask` (crop_size x crop_size, 0/1 or 0/255, the template crop's alpha) warped by
// `query_crop_from_template_crop` (3 x 3, pixels; nearest neighbour, outside = background) and `query_mask`
// (crop_size x crop_size CV_8U, non-zero = object). 0 when both are empty. Throws on masks of other sizes or
// types.
double AlignedSilhouetteIoU(const uint8_t* template_mask, const Eigen::Matrix3d& query_crop_from_template_crop,
                            const cv::Mat& query_mask, int crop_size = 224);

}  // namespace gigapose
