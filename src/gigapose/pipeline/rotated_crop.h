#pragma once

// In-plane rotated crops of an object, cut the way the reference cuts a query (tight box of the rotated mask,
// CropResizePad's scale and letterbox, nearest sampling), and the patch cells of such a crop matched to the crop
// it was rotated from. Used by the rotated query crops (PoseEstimatorOptions::query_rotations, canonical_inplane),
// the templates' rotated copies (OnboardingOptions::inplane_smoothing_deg, PoseEstimatorOptions::angle_search) and
// the rotation-consistency loss's pairs (LossOptions::rotation_weight, train layer). None of these is in the
// reference.
//
// Pixels: x right, y down; a positive angle turns +x towards +y (visually clockwise on screen).

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "gigapose/geometry/crop.h"
#include "gigapose/geometry/patch_grid.h"
#include "gigapose/pipeline/feature_backend.h"

namespace gigapose {

// The crop of an object rotated in-plane by `angle` (radians) about the centre of `box`: the rotated mask pixels
// get a tight integer box, letterboxed to `size` as the reference crop. `rgba` is MaskedRgba(rgb, mask)
// (nn/preprocess.h) of the image that the box and mask are in. Returns the crop (RGB in [0, 1], mask 0/1,
// background black; its crop_from_image is not set) and sets *crop_from_image (image pixels -> crop pixels), a
// similarity that includes the rotation.
CropInput InplaneRotatedCrop(const cv::Mat& rgba, const cv::Mat& mask, const BoxXyxy& box, double angle, int size,
                             Eigen::Matrix3d* crop_from_image);

// The cells of a rotated copy matched to the crop it came from: for each cell whose centre lies in `copy_mask`
// (224 x 224 CV_8U, non-zero = object), the centre mapped by `original_from_copy` (copy pixels -> original crop
// pixels); the original cell holding it is its partner if the point lies inside the crop and, when
// `original_mask` is given (224 x 224 CV_8U), in that mask. PatchMatch.query = the copy's cell, .templ = the
// original's; in the copy's cell order.
std::vector<PatchMatch> RotatedCopyMatches(const cv::Mat& copy_mask, const Eigen::Matrix3d& original_from_copy,
                                           const cv::Mat& original_mask = cv::Mat());

// The network inputs of a template crop and of its copies rotated in-plane by k * 360 / angles degrees, as the
// angle search encodes them: entry k is the copy rotated by k steps, entry 0 the crop itself, masked as onboarding's
// input (MaskedRgba), each copy cut as RotateCrop cuts (about the centre of the mask's tight box). rgb8: 224 x 224
// CV_8UC3; mask: 224 x 224 CV_8U, non-zero = object. Throws on an empty mask.
std::vector<CropInput> InplaneRotatedCopies(const cv::Mat& rgb8, const cv::Mat& mask, int angles);

// A training template crop and its rotated copy (the rotation-consistency loss's self-supervised pair).
struct RotatedCrop {
  cv::Mat rgb;                      // 224 x 224 CV_8UC3, 0 outside the mask
  cv::Mat mask;                     // 224 x 224 CV_8U {0, 255}
  double angle = 0;                 // radians
  std::vector<PatchMatch> matches;  // RotatedCopyMatches: query = cell of the copy, templ = cell of the original
};

// InplaneRotatedCrop of a 224 x 224 crop (rgb CV_8UC3 masked, mask CV_8U > 0 = object) about the centre of its
// mask's tight box, with the copy's cells matched to the crop's (inside its mask). Throws on other sizes or types,
// or an empty mask.
RotatedCrop RotateCrop(const cv::Mat& rgb, const cv::Mat& mask, double angle);

}  // namespace gigapose
