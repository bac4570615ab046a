#include <gtest/gtest.h>

#include "gigapose/geometry/crop.h"
#include "gigapose/util/check.h"

namespace gigapose {
namespace {

// Bit-exact parity with the official CropResizePad lives in nn/preprocess_test.cc (it reads crop.pt).

TEST(Crop, TightBoxIsExclusive) {
  cv::Mat mask = cv::Mat::zeros(10, 20, CV_8U);
  mask.at<uchar>(2, 3) = 255;
  mask.at<uchar>(7, 11) = 1;
  const BoxXyxy box = TightBox(mask);
  EXPECT_EQ(box.x1, 3);
  EXPECT_EQ(box.y1, 2);
  EXPECT_EQ(box.x2, 12);
  EXPECT_EQ(box.y2, 8);
  EXPECT_TRUE(TightBox(cv::Mat::zeros(4, 4, CV_8U)).empty());
}

TEST(Crop, LetterboxMatrixMapsBoxCornersIntoCrop) {
  const BoxXyxy box{21, 2, 178, 289};  // w=157, h=287 (crop.pt image_0)
  const CropTransform t = ComputeCropResizePad(box, 224);
  EXPECT_FLOAT_EQ(t.scale, 224.0f / 287.0f);
  EXPECT_EQ(t.resized_height, 224);  // floor(287 * 0.78048784): the reference's crop.pt images_out has 224 rows
  EXPECT_EQ(t.resized_width, 122);
  EXPECT_EQ(t.pad_top, 0);
  EXPECT_EQ(t.pad_left, 51);
  const Eigen::Vector3d corner = t.crop_from_image * Eigen::Vector3d(box.x1, box.y1, 1);
  EXPECT_NEAR(corner.x(), 51, 1e-4);
  EXPECT_NEAR(corner.y(), 0, 1e-4);
}

TEST(Crop, SquareResizedCropHasNoPadding) {
  const CropTransform t = ComputeCropResizePad(BoxXyxy{12, 2, 256, 246}, 224);
  EXPECT_EQ(t.resized_width, t.resized_height);
  EXPECT_EQ(t.pad_left, 0);
  EXPECT_EQ(t.pad_top, 0);
}

TEST(Crop, EmptyBoxThrows) { EXPECT_THROW(ComputeCropResizePad(BoxXyxy{5, 5, 5, 9}), Error); }

TEST(Crop, ApplyCopiesPixelsAndKeepsType) {
  cv::Mat image(100, 50, CV_8UC3, cv::Scalar(10, 20, 30));
  const CropTransform t = ComputeCropResizePad(BoxXyxy{0, 0, 50, 100}, 224);
  const cv::Mat out = ApplyCropResizePad(image, t);
  EXPECT_EQ(out.rows, 224);
  EXPECT_EQ(out.type(), CV_8UC3);
  EXPECT_EQ(out.at<cv::Vec3b>(112, 112)[2], 30);  // inside the letterboxed crop
  EXPECT_EQ(out.at<cv::Vec3b>(112, 0)[2], 0);     // in the padding
}

TEST(Crop, BoxFromXywhTruncates) {
  const BoxXyxy box = BoxFromXywh(376.7, 226.2, 60.5, 91.9);
  EXPECT_EQ(box.x1, 376);
  EXPECT_EQ(box.y1, 226);
  EXPECT_EQ(box.x2, 437);
  EXPECT_EQ(box.y2, 318);
}

}  // namespace
}  // namespace gigapose
