#include "gigapose/train/augmentation.h"

#include <random>

#include <gtest/gtest.h>

#include "gigapose/util/check.h"

namespace gigapose {
namespace {

cv::Mat RandomImage(int seed, int width = 64, int height = 48) {
  cv::Mat image(height, width, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, 256);
  return image;
}

int MaxAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  double max_value = 0;
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  cv::minMaxLoc(diff.reshape(1), nullptr, &max_value);
  return static_cast<int>(max_value);
}

TEST(Augmentation, FactorOneIsIdentityAndZeroIsTheDegenerateImage) {
  const cv::Mat image = RandomImage(1);
  EXPECT_EQ(MaxAbsDiff(PilBrightness(image, 1.0), image), 0);
  EXPECT_EQ(MaxAbsDiff(PilColor(image, 1.0), image), 0);
  EXPECT_EQ(MaxAbsDiff(PilContrast(image, 1.0), image), 0);
  EXPECT_EQ(MaxAbsDiff(PilSharpness(image, 1.0), image), 0);
  EXPECT_EQ(cv::countNonZero(PilBrightness(image, 0.0).reshape(1)), 0);
  // Color 0: every channel equals PIL's luma.
  const cv::Mat grey = PilColor(image, 0.0);
  const cv::Mat luma = PilLuma(image);
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      for (int c = 0; c < 3; ++c) ASSERT_EQ(grey.at<cv::Vec3b>(y, x)[c], luma.at<uint8_t>(y, x));
    }
  }
  // Contrast 0: a constant image at the rounded mean luma.
  const cv::Mat flat = PilContrast(image, 0.0);
  const int mean = static_cast<int>(cv::mean(luma)[0] + 0.5);
  EXPECT_EQ(MaxAbsDiff(flat, cv::Mat(image.size(), CV_8UC3, cv::Scalar(mean, mean, mean))), 0);
}

TEST(Augmentation, LumaUsesPilWeights) {
  cv::Mat pixel(1, 3, CV_8UC3);
  pixel.at<cv::Vec3b>(0, 0) = cv::Vec3b(255, 0, 0);
  pixel.at<cv::Vec3b>(0, 1) = cv::Vec3b(0, 255, 0);
  pixel.at<cv::Vec3b>(0, 2) = cv::Vec3b(0, 0, 255);
  const cv::Mat luma = PilLuma(pixel);
  EXPECT_EQ(luma.at<uint8_t>(0, 0), 76);   // 0.299 * 255
  EXPECT_EQ(luma.at<uint8_t>(0, 1), 150);  // 0.587 * 255
  EXPECT_EQ(luma.at<uint8_t>(0, 2), 29);   // 0.114 * 255
}

TEST(Augmentation, BlendTruncatesAndClipsLikePil) {
  const cv::Mat a(1, 1, CV_8UC3, cv::Scalar(10, 100, 200));
  const cv::Mat b(1, 1, CV_8UC3, cv::Scalar(20, 50, 250));
  const cv::Vec3b half = PilBlend(a, b, 0.55).at<cv::Vec3b>(0, 0);
  EXPECT_EQ(half, cv::Vec3b(15, 72, 227));  // 15.5, 72.5, 227.5 truncated
  const cv::Vec3b far = PilBlend(a, b, 3.0).at<cv::Vec3b>(0, 0);
  EXPECT_EQ(far, cv::Vec3b(40, 0, 255));  // 40, -50 -> 0, 350 -> 255
}

TEST(Augmentation, GaussianBlurKeepsConstantsAndSmoothsNoise) {
  const cv::Mat constant(30, 40, CV_8UC3, cv::Scalar(17, 130, 250));
  EXPECT_EQ(MaxAbsDiff(PilGaussianBlur(constant, 2), constant), 0);
  const cv::Mat noise = RandomImage(3, 80, 60);
  cv::Scalar mean_in, std_in, mean_out, std_out;
  cv::meanStdDev(noise, mean_in, std_in);
  for (int radius = 1; radius <= 3; ++radius) {
    cv::meanStdDev(PilGaussianBlur(noise, radius), mean_out, std_out);
    EXPECT_LT(std_out[0], std_in[0] / (1.5 * radius));
    EXPECT_NEAR(mean_out[0], mean_in[0], 3.0);
  }
  // An impulse spreads symmetrically.
  cv::Mat impulse(21, 21, CV_8UC3, cv::Scalar(0, 0, 0));
  impulse.at<cv::Vec3b>(10, 10) = cv::Vec3b(255, 255, 255);
  const cv::Mat blurred = PilGaussianBlur(impulse, 1);
  EXPECT_GT(blurred.at<cv::Vec3b>(10, 10)[0], blurred.at<cv::Vec3b>(10, 11)[0]);
  EXPECT_EQ(blurred.at<cv::Vec3b>(10, 11)[0], blurred.at<cv::Vec3b>(10, 9)[0]);
  EXPECT_EQ(blurred.at<cv::Vec3b>(11, 10)[0], blurred.at<cv::Vec3b>(10, 11)[0]);
}

TEST(Augmentation, SeededRunsAreReproducibleAndFollowTheProbabilities) {
  const cv::Mat image = RandomImage(5);
  ColorAugmentationOptions options;
  std::mt19937_64 rng_a(42), rng_b(42);
  for (int i = 0; i < 5; ++i) {
    ColorAugmentationReport ra, rb;
    const cv::Mat a = AugmentColor(image, options, rng_a, &ra);
    const cv::Mat b = AugmentColor(image, options, rng_b, &rb);
    EXPECT_EQ(MaxAbsDiff(a, b), 0);
    EXPECT_EQ(ra.ToString(), rb.ToString());
  }
  std::mt19937_64 rng(7);
  const cv::Mat small = RandomImage(6, 8, 8);
  int applied = 0, brightness = 0, blur = 0;
  const int n = 2000;
  for (int i = 0; i < n; ++i) {
    ColorAugmentationReport report;
    AugmentColor(small, options, rng, &report);
    applied += report.applied;
    brightness += report.brightness >= 0;
    blur += report.blur_radius > 0;
    if (report.brightness >= 0) {
      EXPECT_GE(report.brightness, 0.1);
      EXPECT_LE(report.brightness, 6.0);
    }
    if (report.blur_radius > 0) {
      EXPECT_GE(report.blur_radius, 1);
      EXPECT_LE(report.blur_radius, 3);
    }
  }
  EXPECT_NEAR(applied / double(n), 0.8, 0.04);
  EXPECT_NEAR(brightness / double(n), 0.8 * 0.5, 0.04);
  EXPECT_NEAR(blur / double(n), 0.8 * 0.4, 0.04);
  options.p_all = 0;
  ColorAugmentationReport none;
  EXPECT_EQ(MaxAbsDiff(AugmentColor(image, options, rng, &none), image), 0);
  EXPECT_FALSE(none.applied);
  options.p_all = 1.5;
  EXPECT_THROW(AugmentColor(image, options, rng), gigapose::Error);
  EXPECT_THROW(PilColor(cv::Mat(4, 4, CV_8UC1), 1.0), gigapose::Error);
}

}  // namespace
}  // namespace gigapose
