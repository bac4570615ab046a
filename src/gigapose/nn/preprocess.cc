#include "gigapose/nn/preprocess.h"

#include "gigapose/util/check.h"

namespace gigapose {

void ClipNormalization::Check() const {
  for (int c = 0; c < 3; ++c) GP_CHECK(std[c] > 0) << "CLIP normalisation std[" << c << "] = " << std[c] << " <= 0";
}

cv::Mat MaskedRgba(const cv::Mat& rgb, const cv::Mat& mask) {
  GP_CHECK(!rgb.empty()) << "MaskedRgba: the RGB image is empty";
  GP_CHECK(rgb.type() == CV_8UC3 || rgb.type() == CV_32FC3)
      << "MaskedRgba: the RGB image must be CV_8UC3 or CV_32FC3, got type " << rgb.type() << " with "
      << rgb.channels() << " channels";
  cv::Mat mask01;
  if (mask.empty()) {
    mask01 = cv::Mat::ones(rgb.rows, rgb.cols, CV_32FC1);
  } else {
    GP_CHECK(mask.rows == rgb.rows && mask.cols == rgb.cols)
        << "MaskedRgba: mask is " << mask.cols << "x" << mask.rows << " but the image is " << rgb.cols << "x"
        << rgb.rows;
    GP_CHECK(mask.channels() == 1) << "MaskedRgba: mask must have 1 channel, got " << mask.channels();
    cv::Mat nonzero = mask != 0;  // CV_8U 0/255
    nonzero.convertTo(mask01, CV_32F, 1.0 / 255.0);
  }
  cv::Mat rgb01;
  if (rgb.type() == CV_8UC3) {
    // uint8 / 255 as a float32 division per pixel, as torch does (x.float() / 255).
    rgb01.create(rgb.rows, rgb.cols, CV_32FC3);
    for (int y = 0; y < rgb.rows; ++y) {
      const uchar* in = rgb.ptr<uchar>(y);
      float* o = rgb01.ptr<float>(y);
      for (int x = 0; x < 3 * rgb.cols; ++x) o[x] = static_cast<float>(in[x]) / 255.0f;
    }
  } else {
    rgb01 = rgb;
  }
  cv::Mat out(rgb.rows, rgb.cols, CV_32FC4);
  for (int y = 0; y < rgb.rows; ++y) {
    const cv::Vec3f* in = rgb01.ptr<cv::Vec3f>(y);
    const float* m = mask01.ptr<float>(y);
    cv::Vec4f* o = out.ptr<cv::Vec4f>(y);
    for (int x = 0; x < rgb.cols; ++x) o[x] = cv::Vec4f(in[x][0] * m[x], in[x][1] * m[x], in[x][2] * m[x], m[x]);
  }
  return out;
}

void ClipNormalizeToChw(const cv::Mat& image, const ClipNormalization& norm, std::vector<float>* out) {
  norm.Check();
  GP_CHECK(image.type() == CV_32FC3 || image.type() == CV_32FC4)
      << "CLIP normalisation needs a CV_32FC3/CV_32FC4 image, got type " << image.type() << " with "
      << image.channels() << " channels";
  const int h = image.rows, w = image.cols, ch = image.channels();
  const size_t base = out->size();
  out->resize(base + 3 * static_cast<size_t>(h) * w);
  float* dst = out->data() + base;
  for (int y = 0; y < h; ++y) {
    const float* row = image.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < 3; ++c) {
        dst[(static_cast<size_t>(c) * h + y) * w + x] = (row[x * ch + c] - norm.mean[c]) / norm.std[c];
      }
    }
  }
}

std::vector<float> ClipNormalizeToChw(const cv::Mat& image, const ClipNormalization& norm) {
  std::vector<float> out;
  ClipNormalizeToChw(image, norm, &out);
  return out;
}

cv::Mat ClipNormalize(const cv::Mat& image, const ClipNormalization& norm) {
  norm.Check();
  GP_CHECK(image.type() == CV_32FC3 || image.type() == CV_32FC4)
      << "CLIP normalisation needs a CV_32FC3/CV_32FC4 image, got type " << image.type();
  const int ch = image.channels();
  cv::Mat out(image.rows, image.cols, CV_32FC3);
  for (int y = 0; y < image.rows; ++y) {
    const float* row = image.ptr<float>(y);
    cv::Vec3f* o = out.ptr<cv::Vec3f>(y);
    for (int x = 0; x < image.cols; ++x) {
      for (int c = 0; c < 3; ++c) o[x][c] = (row[x * ch + c] - norm.mean[c]) / norm.std[c];
    }
  }
  return out;
}

void HwcToChw(const cv::Mat& image, int expected_size, std::vector<float>* out) {
  GP_CHECK(image.type() == CV_32FC3) << "network input image must be CV_32FC3 (CLIP-normalised RGB), got type "
                                     << image.type() << " with " << image.channels() << " channels";
  if (expected_size > 0) {
    GP_CHECK(image.rows == expected_size && image.cols == expected_size)
        << "network input image is " << image.cols << "x" << image.rows << ", expected " << expected_size << "x"
        << expected_size;
  }
  const int h = image.rows, w = image.cols;
  const size_t base = out->size();
  out->resize(base + 3 * static_cast<size_t>(h) * w);
  float* dst = out->data() + base;
  for (int y = 0; y < h; ++y) {
    const cv::Vec3f* row = image.ptr<cv::Vec3f>(y);
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < 3; ++c) dst[(static_cast<size_t>(c) * h + y) * w + x] = row[x][c];
    }
  }
}

PreparedCrop PrepareCrop(const cv::Mat& rgb, const cv::Mat& mask, const BoxXyxy& box, int target_size,
                         const ClipNormalization& norm) {
  PreparedCrop crop;
  crop.transform = ComputeCropResizePad(box, target_size);
  crop.rgba = ApplyCropResizePad(MaskedRgba(rgb, mask), crop.transform);
  cv::extractChannel(crop.rgba, crop.mask, 3);
  ClipNormalizeToChw(crop.rgba, norm, &crop.chw);
  return crop;
}

}  // namespace gigapose
