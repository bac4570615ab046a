#include "gigapose/pipeline/rotated_crop.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "gigapose/nn/preprocess.h"
#include "gigapose/util/check.h"

namespace gigapose {

CropInput InplaneRotatedCrop(const cv::Mat& rgba, const cv::Mat& mask, const BoxXyxy& box, double angle, int size,
                           Eigen::Matrix3d* crop_from_image) {
  const double c = std::cos(angle), s = std::sin(angle);
  const double cx = 0.5 * (box.x1 + box.x2), cy = 0.5 * (box.y1 + box.y2);
  // The margin keeps rotated coordinates positive. It is not a whole number of pixels, so at angle 0 the tight
  // box can come out one pixel wider than the reference's (a 0.4 % smaller scale). Kept as it is: a whole-pixel
  // margin was tried (2026-12-24) and changed no yardstick figure beyond noise, but it flipped the demo's real
  // image to a 180-degree-rotated pose at a higher RANSAC score (docs/MODEL.md, Session 10), and every measured
  // recommendation of the shipped file was chosen with this crop.
  const double margin = std::hypot(box.width(), box.height()) + 2.0;
  Eigen::Matrix3d rotated_from_image;
  rotated_from_image << c, -s, margin - c * cx + s * cy, s, c, margin - s * cx - c * cy, 0, 0, 1;
  // Tight box of the rotated mask pixels (their centres, +-0.5 px), as integers.
  std::vector<cv::Point> pixels;
  cv::findNonZero(mask(cv::Rect(box.x1, box.y1, box.width(), box.height()) & cv::Rect(0, 0, mask.cols, mask.rows)),
                  pixels);
  double x_min = 1e30, y_min = 1e30, x_max = -1e30, y_max = -1e30;
  const int ox = std::max(box.x1, 0), oy = std::max(box.y1, 0);
  for (const cv::Point& p : pixels) {
    const Eigen::Vector3d q = rotated_from_image * Eigen::Vector3d(p.x + ox + 0.5, p.y + oy + 0.5, 1.0);
    x_min = std::min(x_min, q.x()), x_max = std::max(x_max, q.x());
    y_min = std::min(y_min, q.y()), y_max = std::max(y_max, q.y());
  }
  BoxXyxy rotated_box;
  rotated_box.x1 = static_cast<int>(std::floor(x_min - 0.5));
  rotated_box.y1 = static_cast<int>(std::floor(y_min - 0.5));
  rotated_box.x2 = std::max(rotated_box.x1 + 1, static_cast<int>(std::ceil(x_max + 0.5)));
  rotated_box.y2 = std::max(rotated_box.y1 + 1, static_cast<int>(std::ceil(y_max + 0.5)));
  *crop_from_image = ComputeCropResizePad(rotated_box, size).crop_from_image * rotated_from_image;
  // Nearest sampling of the pixel whose area holds the destination pixel centre (floor of the mapped centre),
  // the rule of the reference's nearest resize.
  Eigen::Matrix3d shift_in = Eigen::Matrix3d::Identity(), shift_out = Eigen::Matrix3d::Identity();
  shift_in.topRightCorner<2, 1>().setConstant(0.5);
  shift_out.topRightCorner<2, 1>().setConstant(-0.5);
  const Eigen::Matrix3d image_from_crop = shift_out * crop_from_image->inverse() * shift_in;
  cv::Mat warp(2, 3, CV_64F);
  for (int r = 0; r < 2; ++r)
    for (int k = 0; k < 3; ++k) warp.at<double>(r, k) = image_from_crop(r, k);
  cv::Mat crop;
  cv::warpAffine(rgba, crop, warp, cv::Size(size, size), cv::INTER_NEAREST | cv::WARP_INVERSE_MAP,
                 cv::BORDER_CONSTANT, cv::Scalar::all(0));
  return CropInputFromRgba(crop);
}

std::vector<PatchMatch> RotatedCopyMatches(const cv::Mat& copy_mask, const Eigen::Matrix3d& original_from_copy,
                                           const cv::Mat& original_mask) {
  std::vector<PatchMatch> matches;
  for (int index = 0; index < kPatchCount; ++index) {
    const PatchCell cell = PatchCell::FromIndex(index);
    const Eigen::Vector2d centre = cell.Centre();
    if (copy_mask.at<uint8_t>(static_cast<int>(centre.y()), static_cast<int>(centre.x())) == 0) continue;
    const Eigen::Vector2d p = (original_from_copy * centre.homogeneous()).hnormalized();
    const int x = static_cast<int>(std::floor(p.x())), y = static_cast<int>(std::floor(p.y()));
    if (x < 0 || y < 0 || x >= kCropSize || y >= kCropSize) continue;
    if (!original_mask.empty() && original_mask.at<uint8_t>(y, x) == 0) continue;
    PatchMatch m;
    m.query = cell;
    m.templ = PatchCell{x / kPatchSize, y / kPatchSize};
    matches.push_back(m);
  }
  return matches;
}

std::vector<CropInput> InplaneRotatedCopies(const cv::Mat& rgb8, const cv::Mat& mask, int angles) {
  GP_CHECK(angles >= 1) << "InplaneRotatedCopies: angles must be >= 1, got " << angles;
  GP_CHECK(rgb8.type() == CV_8UC3 && rgb8.size() == cv::Size(kCropSize, kCropSize) && mask.type() == CV_8U &&
           mask.size() == rgb8.size())
      << "InplaneRotatedCopies: expects a " << kCropSize << " x " << kCropSize << " CV_8UC3 crop and CV_8U mask, got "
      << rgb8.cols << " x " << rgb8.rows << " type " << rgb8.type() << " and mask type " << mask.type();
  const cv::Mat object = mask != 0;
  const BoxXyxy box = TightBox(object);
  GP_CHECK(!box.empty()) << "InplaneRotatedCopies: the mask is empty";
  const cv::Mat rgba = MaskedRgba(rgb8, object);
  std::vector<CropInput> copies;
  copies.push_back(CropInputFromRgba(rgba));
  for (int k = 1; k < angles; ++k) {
    Eigen::Matrix3d unused;
    copies.push_back(InplaneRotatedCrop(rgba, object, box, 2.0 * M_PI * k / angles, kCropSize, &unused));
  }
  return copies;
}

RotatedCrop RotateCrop(const cv::Mat& rgb, const cv::Mat& mask, double angle) {
  GP_CHECK(rgb.rows == kCropSize && rgb.cols == kCropSize && rgb.type() == CV_8UC3)
      << "RotateCrop: the image must be " << kCropSize << "x" << kCropSize << " RGB, got " << rgb.cols << "x"
      << rgb.rows << " type " << rgb.type();
  GP_CHECK(mask.rows == kCropSize && mask.cols == kCropSize && mask.type() == CV_8U)
      << "RotateCrop: the mask must be " << kCropSize << "x" << kCropSize << " 8-bit, got " << mask.cols << "x"
      << mask.rows << " type " << mask.type();
  const BoxXyxy box = TightBox(mask);
  GP_CHECK(!box.empty()) << "RotateCrop: the mask is empty";
  Eigen::Matrix3d copy_from_crop;
  const CropInput copy = InplaneRotatedCrop(MaskedRgba(rgb, mask), mask, box, angle, kCropSize, &copy_from_crop);
  RotatedCrop out;
  out.angle = angle;
  copy.rgb.convertTo(out.rgb, CV_8UC3, 255.0);
  out.mask = copy.mask * 255;
  out.matches = RotatedCopyMatches(out.mask, copy_from_crop.inverse(), mask);
  return out;
}

}  // namespace gigapose
