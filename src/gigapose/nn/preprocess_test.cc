#include "gigapose/nn/preprocess.h"

#include <gtest/gtest.h>

#include <cmath>

#include "gigapose/nn/pt_fixture.h"
#include "gigapose/util/check.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// The value of element i of a crop fixture tensor: float32 as stored by the official fixture, or, in the
// in-repository subset, a uint8 k standing for k / denominator (make_subsets.py checked that this float32 division
// gives back the official float32 bit for bit).
float FixtureValue(const FixtureTensor& t, size_t i, float denominator) {
  return t.dtype == "uint8" ? static_cast<float>(t.values[i]) / denominator : static_cast<float>(t.values[i]);
}

// C x H x W CHW fixture tensor -> H x W CV_32FC(C).
cv::Mat ChwToMat(const FixtureTensor& t, float denominator) {
  EXPECT_EQ(t.shape.size(), 3u);
  const int c = static_cast<int>(t.shape[0]), h = static_cast<int>(t.shape[1]), w = static_cast<int>(t.shape[2]);
  cv::Mat out(h, w, CV_32FC(c));
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      for (int k = 0; k < c; ++k) {
        out.ptr<float>(y)[x * c + k] = FixtureValue(t, (static_cast<size_t>(k) * h + y) * w + x, denominator);
      }
    }
  }
  return out;
}

// On the in-repository subset (testdata/reference/crop_subset.pt: the three images, channel R only) and, when
// ../shared holds it, the full official fixture (four channels). Sizes, channels and count come from the file.
class CropFixture : public ::testing::TestWithParam<std::string> {};

TEST_P(CropFixture, CropResizePadIsBitExactWithTheOfficialCrop) {
  const std::string shared = "fixtures/reference/crop.pt";
  const std::string path = gigapose::testing::FixturePath(GetParam(), "reference/crop_subset.pt", shared);
  if (path.empty()) GTEST_SKIP() << gigapose::testing::MissingSharedMessage(shared);
  const PtFixture f = PtFixture::Load(path);
  const float denominator =
      f.Has("subset.uint8_denominator") ? static_cast<float>(f.Get("subset.uint8_denominator").scalar()) : 1.f;
  const std::vector<int64_t> boxes = f.Get("boxes").AsInt64();
  const FixtureTensor& images_out = f.Get("images_out");
  const FixtureTensor& matrices = f.Get("M");
  const int target = static_cast<int>(f.Get("cfg.target_size").scalar());
  ASSERT_EQ(images_out.shape.size(), 4u);
  const int num_images = static_cast<int>(f.Get("boxes").shape[0]);
  const int channels = static_cast<int>(images_out.shape[1]);
  ASSERT_EQ(images_out.shape[0], num_images);
  ASSERT_EQ(images_out.shape[2], target);
  ASSERT_EQ(images_out.shape[3], target);
  ASSERT_EQ(matrices.shape[0], num_images);
  EXPECT_FALSE(f.Has("image_" + std::to_string(num_images))) << "more images than boxes";
  for (int i = 0; i < num_images; ++i) {
    SCOPED_TRACE("image_" + std::to_string(i));
    const FixtureTensor& input = f.Get("image_" + std::to_string(i));
    ASSERT_EQ(input.shape[0], channels);
    const cv::Mat image = ChwToMat(input, denominator);
    const BoxXyxy box{static_cast<int>(boxes[4 * i]), static_cast<int>(boxes[4 * i + 1]),
                      static_cast<int>(boxes[4 * i + 2]), static_cast<int>(boxes[4 * i + 3])};
    const CropTransform t = ComputeCropResizePad(box, target);
    EXPECT_EQ(t.scale, static_cast<float>(matrices.values[i * 9])) << "s must equal the reference M[0][0] exactly";
    const cv::Mat crop = ApplyCropResizePad(image, t);
    ASSERT_EQ(crop.type(), CV_32FC(channels));
    ASSERT_EQ(crop.rows, target);
    ASSERT_EQ(crop.cols, target);
    int64_t mismatches = 0;
    for (int y = 0; y < target; ++y) {
      for (int x = 0; x < target; ++x) {
        for (int k = 0; k < channels; ++k) {
          const float expected =
              FixtureValue(images_out, ((static_cast<size_t>(i) * channels + k) * target + y) * target + x, denominator);
          mismatches += crop.ptr<float>(y)[x * channels + k] != expected;
        }
      }
    }
    EXPECT_EQ(mismatches, 0) << "images_out must be reproduced exactly";
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(t.crop_from_image(r, c), matrices.values[(i * 3 + r) * 3 + c], 1e-6) << "M(" << r << ", " << c << ")";
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Fixtures, CropFixture, ::testing::ValuesIn(gigapose::testing::FixtureSources()),
                         [](const auto& info) { return info.param; });

TEST(Preprocess, MaskedRgbaAndClipNormalisation) {
  cv::Mat rgb(2, 3, CV_8UC3, cv::Scalar(255, 0, 51));
  cv::Mat mask = cv::Mat::zeros(2, 3, CV_8UC1);
  mask.at<uchar>(0, 1) = 1;
  const cv::Mat rgba = MaskedRgba(rgb, mask);
  ASSERT_EQ(rgba.type(), CV_32FC4);
  EXPECT_EQ(rgba.at<cv::Vec4f>(0, 1), cv::Vec4f(1.f, 0.f, 51.f / 255.f, 1.f));
  EXPECT_EQ(rgba.at<cv::Vec4f>(1, 2), cv::Vec4f(0.f, 0.f, 0.f, 0.f));
  const ClipNormalization norm;
  const std::vector<float> chw = ClipNormalizeToChw(rgba, norm);
  ASSERT_EQ(chw.size(), 3u * 6u);
  // Channel-major: channel c, row y, column x at (c * 2 + y) * 3 + x.
  EXPECT_FLOAT_EQ(chw[(0 * 2 + 0) * 3 + 1], (1.f - 0.48145466f) / 0.26862954f);
  EXPECT_FLOAT_EQ(chw[(2 * 2 + 0) * 3 + 1], (51.f / 255.f - 0.40821073f) / 0.27577711f);
  // Masked background is black, i.e. -mean/std (about -1.79, -1.75, -1.48).
  EXPECT_NEAR(chw[(0 * 2 + 1) * 3 + 2], -1.7923, 1e-4);
  EXPECT_NEAR(chw[(1 * 2 + 1) * 3 + 2], -1.7521, 1e-4);
  EXPECT_NEAR(chw[(2 * 2 + 1) * 3 + 2], -1.4802, 1e-4);
  // The HWC form holds the same numbers.
  const cv::Mat hwc = ClipNormalize(rgba, norm);
  std::vector<float> from_hwc;
  HwcToChw(hwc, 0, &from_hwc);
  EXPECT_EQ(from_hwc, chw);
}

TEST(Preprocess, PrepareCropGivesNetworkInput) {
  cv::Mat rgb(100, 80, CV_8UC3, cv::Scalar(10, 20, 30));
  cv::Mat mask = cv::Mat::zeros(100, 80, CV_8UC1);
  mask(cv::Rect(20, 10, 40, 60)).setTo(255);
  const PreparedCrop crop = PrepareCrop(rgb, mask, TightBox(mask));
  EXPECT_EQ(crop.chw.size(), 3u * 224 * 224);
  EXPECT_EQ(crop.mask.type(), CV_32FC1);
  EXPECT_EQ(crop.mask.rows, 224);
  // 40x60 box -> scale 224/60, width 149: letterboxed with zero (masked-out) columns on both sides.
  EXPECT_EQ(crop.mask.at<float>(112, 112), 1.f);
  EXPECT_EQ(crop.mask.at<float>(112, 0), 0.f);
  EXPECT_NEAR(crop.chw[112 * 224 + 112], (10.f / 255.f - 0.48145466f) / 0.26862954f, 1e-6);
  EXPECT_NEAR(crop.transform.crop_from_image(0, 0), 224.0 / 60.0, 1e-6);
}

TEST(Preprocess, RejectsBadShapesAndTypes) {
  const cv::Mat rgb(10, 10, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_THROW(MaskedRgba(rgb, cv::Mat::zeros(9, 10, CV_8UC1)), Error);
  EXPECT_THROW(MaskedRgba(cv::Mat(10, 10, CV_8UC1), cv::Mat()), Error);
  EXPECT_THROW(MaskedRgba(cv::Mat(), cv::Mat()), Error);
  EXPECT_THROW(ClipNormalizeToChw(cv::Mat(10, 10, CV_8UC3)), Error);
  std::vector<float> out;
  EXPECT_THROW(HwcToChw(cv::Mat::zeros(10, 10, CV_32FC3), 224, &out), Error);
  EXPECT_THROW(HwcToChw(cv::Mat::zeros(224, 224, CV_32FC4), 224, &out), Error);
  EXPECT_NO_THROW(HwcToChw(cv::Mat::zeros(224, 224, CV_32FC3), 224, &out));
  ClipNormalization bad;
  bad.std[1] = 0;
  EXPECT_THROW(bad.Check(), Error);
  EXPECT_THROW(PrepareCrop(rgb, cv::Mat(), BoxXyxy{5, 5, 5, 9}), Error);
}

}  // namespace
}  // namespace gigapose
