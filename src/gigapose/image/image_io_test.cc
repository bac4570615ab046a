#include "gigapose/image/image_io.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// RGB in, the same pixels back from the PNG (OpenCV reads BGR); bad paths and images are errors naming them.
TEST(ImageIo, WriteImageRgbWritesThePixelsInRgbOrder) {
  const std::string dir = testing::CreateTestDir();
  cv::Mat rgb(4, 5, CV_8UC3, cv::Scalar(10, 20, 30));
  rgb.at<cv::Vec3b>(1, 2) = cv::Vec3b(255, 0, 0);
  const std::string path = JoinPaths(dir, "picture.png");
  WriteImageRgb(path, rgb);
  const cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_EQ(bgr.size(), rgb.size());
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(30, 20, 10));
  EXPECT_EQ(bgr.at<cv::Vec3b>(1, 2), cv::Vec3b(0, 0, 255));
  EXPECT_FALSE(FileExists(path + ".tmp"));
  EXPECT_THROW(WriteImageRgb(JoinPaths(dir, "no_extension"), rgb), gigapose::Error);
  EXPECT_THROW(WriteImageRgb(JoinPaths(dir, "missing/dir.png"), rgb), gigapose::Error);
  EXPECT_THROW(WriteImageRgb(JoinPaths(dir, "grey.png"), cv::Mat(4, 4, CV_8U)), gigapose::Error);
}

// What WriteImageRgb writes, ReadImageRgb reads back unchanged; ReadMask maps any non-zero value to 1.
TEST(ImageIo, ReadsBackRgbAndBinaryMasks) {
  const std::string dir = testing::CreateTestDir();
  cv::Mat rgb(3, 4, CV_8UC3, cv::Scalar(1, 2, 3));
  rgb.at<cv::Vec3b>(2, 1) = cv::Vec3b(200, 100, 50);
  WriteImageRgb(JoinPaths(dir, "rgb.png"), rgb);
  const cv::Mat back = ReadImageRgb(JoinPaths(dir, "rgb.png"));
  ASSERT_EQ(back.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(back, rgb, cv::NORM_INF), 0);

  cv::Mat mask = cv::Mat::zeros(3, 4, CV_8U);
  mask.at<uint8_t>(1, 1) = 7;
  mask.at<uint8_t>(2, 3) = 255;
  ASSERT_TRUE(cv::imwrite(JoinPaths(dir, "mask.png"), mask));
  const cv::Mat binary = ReadMask(JoinPaths(dir, "mask.png"));
  EXPECT_EQ(cv::countNonZero(binary), 2);
  EXPECT_EQ(binary.at<uint8_t>(1, 1), 1);
  EXPECT_EQ(binary.at<uint8_t>(2, 3), 1);

  EXPECT_THROW(ReadImageRgb(JoinPaths(dir, "missing.png")), gigapose::Error);
  EXPECT_THROW(ReadMask(JoinPaths(dir, "missing.png")), gigapose::Error);
  WriteTextFile(JoinPaths(dir, "text.png"), "not an image");
  EXPECT_THROW(ReadImageRgb(JoinPaths(dir, "text.png")), gigapose::Error);
}

}  // namespace
}  // namespace gigapose
