#include "gigapose/estimators/silhouette_score.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "gigapose/util/check.h"

namespace gigapose {
namespace {

constexpr int kSize = 224;

// An upright bar (40 wide, 160 tall) centred in the crop, 0/1.
cv::Mat UprightBar() {
  cv::Mat mask = cv::Mat::zeros(kSize, kSize, CV_8UC1);
  cv::rectangle(mask, cv::Rect(92, 32, 40, 160), cv::Scalar(1), cv::FILLED);
  return mask;
}

// The 2D similarity rotating by `deg` about the crop centre (112, 112).
Eigen::Matrix3d RotationAboutCentre(double deg) {
  const double a = deg * M_PI / 180.0, c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3d m;
  m << c, -s, 112 - c * 112 + s * 112, s, c, 112 - s * 112 - c * 112, 0, 0, 1;
  return m;
}

TEST(AlignedSilhouetteIoU, IsOneForTheSameMaskUnderTheIdentity) {
  const cv::Mat bar = UprightBar();
  EXPECT_DOUBLE_EQ(AlignedSilhouetteIoU(bar.ptr<uint8_t>(), Eigen::Matrix3d::Identity(), bar), 1.0);
}

TEST(AlignedSilhouetteIoU, SeesTheInPlaneAngleOfAnElongatedShape) {
  const cv::Mat bar = UprightBar();
  cv::Mat lying = cv::Mat::zeros(kSize, kSize, CV_8UC1);
  cv::rectangle(lying, cv::Rect(32, 92, 160, 40), cv::Scalar(255), cv::FILLED);  // 0/255 query masks count too
  // The upright template turned by 90 degrees lies on the query; unturned, they share only the centre square.
  EXPECT_GT(AlignedSilhouetteIoU(bar.ptr<uint8_t>(), RotationAboutCentre(90), lying), 0.95);
  const double unturned = AlignedSilhouetteIoU(bar.ptr<uint8_t>(), Eigen::Matrix3d::Identity(), lying);
  EXPECT_NEAR(unturned, 1600.0 / (2 * 6400 - 1600), 1e-9);
  // The IoU falls as the angle moves away from the right one.
  const double off_by_22 = AlignedSilhouetteIoU(bar.ptr<uint8_t>(), RotationAboutCentre(90 + 22.5), lying);
  EXPECT_LT(off_by_22, 0.7);
  EXPECT_GT(off_by_22, unturned);
}

TEST(AlignedSilhouetteIoU, SeesTheScaleAndTheShift) {
  const cv::Mat bar = UprightBar();
  Eigen::Matrix3d half_size = Eigen::Matrix3d::Identity();
  half_size(0, 0) = half_size(1, 1) = 0.5;
  half_size(0, 2) = half_size(1, 2) = 56;  // shrinks about the centre
  EXPECT_NEAR(AlignedSilhouetteIoU(bar.ptr<uint8_t>(), half_size, bar), 0.25, 0.01);
  Eigen::Matrix3d out_of_the_crop = Eigen::Matrix3d::Identity();
  out_of_the_crop(0, 2) = 300;
  EXPECT_DOUBLE_EQ(AlignedSilhouetteIoU(bar.ptr<uint8_t>(), out_of_the_crop, bar), 0.0);
}

TEST(AlignedSilhouetteIoU, IsZeroForTwoEmptyMasksAndRefusesAMaskOfAnotherSize) {
  const cv::Mat empty = cv::Mat::zeros(kSize, kSize, CV_8UC1);
  EXPECT_DOUBLE_EQ(AlignedSilhouetteIoU(empty.ptr<uint8_t>(), Eigen::Matrix3d::Identity(), empty), 0.0);
  const cv::Mat small = cv::Mat::zeros(112, 112, CV_8UC1);
  try {
    AlignedSilhouetteIoU(empty.ptr<uint8_t>(), Eigen::Matrix3d::Identity(), small);
    FAIL() << "a 112 x 112 query mask was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("112 x 112"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace gigapose
