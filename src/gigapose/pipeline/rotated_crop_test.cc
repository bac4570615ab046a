#include "gigapose/pipeline/rotated_crop.h"

#include <cmath>

#include <gmock/gmock.h>
#include <opencv2/imgproc.hpp>
#include <gtest/gtest.h>

#include "gigapose/nn/preprocess.h"
#include "gigapose/util/check.h"

namespace gigapose {
namespace {

// A crop whose colour names the patch cell: R = 16 x + 8, G = 16 y + 8 (x, y the cell), B = 200.
cv::Mat CellColouredCrop() {
  cv::Mat rgb(kCropSize, kCropSize, CV_8UC3);
  for (int y = 0; y < kCropSize; ++y) {
    for (int x = 0; x < kCropSize; ++x) {
      rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(16 * (x / kPatchSize) + 8, 16 * (y / kPatchSize) + 8, 200);
    }
  }
  return rgb;
}

PatchCell CellOfColour(const cv::Vec3b& colour) { return PatchCell{colour[0] / 16, colour[1] / 16}; }

TEST(RotateCrop, ZeroAngleKeepsTheCrop) {
  cv::Mat mask = cv::Mat::zeros(kCropSize, kCropSize, CV_8U);
  mask(cv::Rect(0, 56, kCropSize, 112)).setTo(255);  // a letterboxed object: its box already fills the crop's width
  cv::Mat rgb = CellColouredCrop();
  rgb.setTo(cv::Scalar::all(0), mask == 0);
  const RotatedCrop copy = RotateCrop(rgb, mask, 0.0);
  // InplaneRotatedCrop's box may be one pixel wider (rotated_crop.cc): the mask edges move by at most a pixel.
  EXPECT_LE(cv::countNonZero(copy.mask != mask), 2 * kCropSize);
  EXPECT_EQ(copy.matches.size(), 16u * 8u) << "every cell whose centre is in the mask";
  for (const PatchMatch& m : copy.matches) {
    EXPECT_EQ(m.query, m.templ);
    const cv::Point centre(static_cast<int>(m.query.Centre().x()), static_cast<int>(m.query.Centre().y()));
    EXPECT_EQ(CellOfColour(copy.rgb.at<cv::Vec3b>(centre)), m.templ);
  }
}

TEST(InplaneRotatedCrop, ZeroAngleIsTheReferenceCropWithinAPixel) {
  cv::Mat rgb = CellColouredCrop(), mask = cv::Mat::zeros(kCropSize, kCropSize, CV_8U);
  for (const cv::Rect& object : {cv::Rect(20, 31, 101, 60), cv::Rect(7, 40, 150, 151), cv::Rect(50, 0, 64, 224)}) {
    mask.setTo(0);
    mask(object).setTo(255);
    const BoxXyxy box = TightBox(mask);
    Eigen::Matrix3d crop_from_image;
    const CropInput rotated = InplaneRotatedCrop(MaskedRgba(rgb, mask), mask, box, 0.0, kCropSize, &crop_from_image);
    const CropTransform reference = ComputeCropResizePad(box, kCropSize);
    for (const Eigen::Vector2d& corner : {Eigen::Vector2d(box.x1, box.y1), Eigen::Vector2d(box.x2, box.y2)}) {
      const Eigen::Vector3d a = crop_from_image * corner.homogeneous();
      const Eigen::Vector3d b = reference.crop_from_image * corner.homogeneous();
      EXPECT_LT((a - b).norm(), 1.5 * reference.scale) << object << ": the box's corners move by about an image pixel";
    }
    cv::Mat reference_mask;
    ApplyCropResizePad(mask, reference).convertTo(reference_mask, CV_8U, 1.0 / 255);
    EXPECT_LE(cv::countNonZero(rotated.mask != reference_mask), 3 * kCropSize) << object;
    EXPECT_GT(cv::countNonZero(rotated.mask), 0.97 * cv::countNonZero(reference_mask)) << object;
  }
}

TEST(RotateCrop, QuarterTurnMapsEveryCell) {
  const cv::Mat mask(kCropSize, kCropSize, CV_8U, cv::Scalar(255));
  const RotatedCrop copy = RotateCrop(CellColouredCrop(), mask, M_PI / 2);
  ASSERT_EQ(copy.matches.size(), static_cast<size_t>(kPatchCount));
  for (const PatchMatch& m : copy.matches) {
    // (u, v) -> (-v, u) about the centre (x right, y down): the copy's cell (x, y) shows the original's (y, 15 - x).
    EXPECT_EQ(m.templ, (PatchCell{m.query.y, kPatchGrid - 1 - m.query.x})) << "copy cell " << m.query.index();
    const cv::Point centre(static_cast<int>(m.query.Centre().x()), static_cast<int>(m.query.Centre().y()));
    EXPECT_EQ(CellOfColour(copy.rgb.at<cv::Vec3b>(centre)), m.templ) << "the pixels moved with the cells";
  }
}

TEST(RotateCrop, MatchesFollowThePixelsAtAnyAngle) {
  // A disc, so the copy is re-fitted to a box of the same size at every angle, coloured by the pixel's own
  // coordinates (R = x, G = y): the copy's colour at a cell centre says where in the original that pixel came from.
  cv::Mat mask = cv::Mat::zeros(kCropSize, kCropSize, CV_8U);
  cv::circle(mask, cv::Point(112, 112), 100, cv::Scalar(255), cv::FILLED);
  cv::Mat rgb(kCropSize, kCropSize, CV_8UC3);
  for (int y = 0; y < kCropSize; ++y) {
    for (int x = 0; x < kCropSize; ++x) rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(x, y, 200);
  }
  rgb.setTo(cv::Scalar::all(0), mask == 0);
  for (double deg : {22.5, 45.0, 137.0, 200.0, 333.0}) {
    const RotatedCrop copy = RotateCrop(rgb, mask, deg * M_PI / 180);
    EXPECT_GT(copy.matches.size(), 150u) << deg << " deg: a disc of radius 100 covers ~160 cells";
    int inside = 0;
    for (const PatchMatch& m : copy.matches) {
      const cv::Point centre(static_cast<int>(m.query.Centre().x()), static_cast<int>(m.query.Centre().y()));
      ASSERT_GT(copy.mask.at<uint8_t>(centre), 0);
      const cv::Vec3b c = copy.rgb.at<cv::Vec3b>(centre);
      // The original pixel lies in the partner cell, up to the nearest resize's pixel (and 1 px of slack).
      const Eigen::Vector2d lo = m.templ.Corner() - Eigen::Vector2d::Constant(2);
      const Eigen::Vector2d hi = m.templ.Corner() + Eigen::Vector2d::Constant(kPatchSize + 2);
      if (c[0] >= lo.x() && c[0] <= hi.x() && c[1] >= lo.y() && c[1] <= hi.y()) ++inside;
    }
    // Within a pixel of the disc's rim the bilinear sampling blends in the black background.
    EXPECT_GE(inside, 0.95 * copy.matches.size()) << deg << " deg";
  }
}

// The angle search's copies of a template: entry 0 the masked crop itself, entry k the crop turned by k steps, cut
// as RotateCrop cuts it (a quarter turn of the full crop maps every cell as above).
TEST(InplaneRotatedCopies, EntryKIsTheCropTurnedByKSteps) {
  const cv::Mat full(kCropSize, kCropSize, CV_8U, cv::Scalar(255));
  const std::vector<CropInput> copies = InplaneRotatedCopies(CellColouredCrop(), full, 4);
  ASSERT_EQ(copies.size(), 4u);
  const RotatedCrop quarter = RotateCrop(CellColouredCrop(), full, M_PI / 2);
  for (int k = 0; k < 4; ++k) {
    ASSERT_EQ(copies[k].rgb.type(), CV_32FC3);
    const cv::Point centre(kPatchSize * 3 + kPatchSize / 2, kPatchSize * 5 + kPatchSize / 2);  // cell (3, 5)
    const cv::Vec3f c = copies[k].rgb.at<cv::Vec3f>(centre);
    const PatchCell shown = CellOfColour(cv::Vec3b(std::lround(255 * c[0]), std::lround(255 * c[1]), 200));
    // Each quarter turn: the copy's cell (x, y) shows the cell (y, 15 - x) of the one turned a step less.
    PatchCell expected{3, 5};
    for (int step = 0; step < k; ++step) expected = PatchCell{expected.y, kPatchGrid - 1 - expected.x};
    EXPECT_EQ(shown, expected) << "entry " << k;
  }
  cv::Mat quarter_rgb;
  copies[1].rgb.convertTo(quarter_rgb, CV_8UC3, 255.0);
  EXPECT_EQ(cv::norm(quarter_rgb, quarter.rgb, cv::NORM_INF), 0.0) << "entry 1 is RotateCrop's quarter turn";
  EXPECT_THROW(InplaneRotatedCopies(CellColouredCrop(), cv::Mat::zeros(kCropSize, kCropSize, CV_8U), 4), Error);
}

TEST(RotateCrop, RejectsBadInput) {
  const cv::Mat rgb = CellColouredCrop();
  const auto message = [](const cv::Mat& image, const cv::Mat& mask) -> std::string {
    try {
      RotateCrop(image, mask, 0.3);
    } catch (const Error& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_THAT(message(rgb, cv::Mat::zeros(kCropSize, kCropSize, CV_8U)), ::testing::HasSubstr("mask is empty"));
  EXPECT_THAT(message(rgb(cv::Rect(0, 0, 100, 100)).clone(), cv::Mat(100, 100, CV_8U, cv::Scalar(255))),
              ::testing::HasSubstr("must be 224x224 RGB, got 100x100"));
}

}  // namespace
}  // namespace gigapose
