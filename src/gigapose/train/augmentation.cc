#include "gigapose/train/augmentation.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "gigapose/util/check.h"

namespace gigapose {

void ColorAugmentationOptions::Check() const {
  auto prob = [](double p, const char* name) {
    GP_CHECK(p >= 0 && p <= 1) << "ColorAugmentationOptions." << name << " must be in [0, 1], got " << p;
  };
  prob(p_all, "p_all");
  prob(blur_p, "blur_p");
  prob(sharpness_p, "sharpness_p");
  prob(contrast_p, "contrast_p");
  prob(brightness_p, "brightness_p");
  prob(color_p, "color_p");
  GP_CHECK(blur_radius_min >= 0 && blur_radius_min <= blur_radius_max)
      << "ColorAugmentationOptions: blur radius range [" << blur_radius_min << ", " << blur_radius_max
      << "] is invalid";
  auto range = [](double lo, double hi, const char* name) {
    GP_CHECK(lo >= 0 && lo <= hi) << "ColorAugmentationOptions: " << name << " range [" << lo << ", " << hi
                                  << "] is invalid";
  };
  range(sharpness_min, sharpness_max, "sharpness");
  range(contrast_min, contrast_max, "contrast");
  range(brightness_min, brightness_max, "brightness");
  range(color_min, color_max, "color");
}

std::string ColorAugmentationReport::ToString() const {
  std::ostringstream s;
  s << "applied=" << applied << " blur=" << blur_radius << " sharpness=" << sharpness << " contrast=" << contrast
    << " brightness=" << brightness << " color=" << color;
  return s.str();
}

namespace {

void CheckRgb(const cv::Mat& rgb, const char* what) {
  GP_CHECK(!rgb.empty() && rgb.type() == CV_8UC3) << what << ": expected a CV_8UC3 RGB image, got type "
                                                  << rgb.type() << " size " << rgb.cols << "x" << rgb.rows;
}

// PIL ImageFilter BoxBlur.c: one horizontal extended-box pass over every row of an interleaved uint8 image
// with `channels` channels (in == out allowed).
void HorizontalBoxBlur(const cv::Mat& in, cv::Mat& out, float float_radius) {
  const int channels = in.channels();
  const int width = in.cols;
  const int radius = static_cast<int>(float_radius);
  const uint32_t ww = static_cast<uint32_t>(static_cast<float>(1 << 24) / (float_radius * 2 + 1));
  const uint32_t fw = ((1u << 24) - static_cast<uint32_t>(radius * 2 + 1) * ww) / 2;
  std::vector<uint8_t> line(static_cast<size_t>(width) * channels);
  for (int y = 0; y < in.rows; ++y) {
    const uint8_t* src = in.ptr<uint8_t>(y);
    std::copy(src, src + line.size(), line.begin());
    uint8_t* dst = out.ptr<uint8_t>(y);
    auto px = [&](int x, int c) -> uint32_t { return line[static_cast<size_t>(std::clamp(x, 0, width - 1)) * channels + c]; };
    for (int c = 0; c < channels; ++c) {
      for (int x = 0; x < width; ++x) {
        uint64_t acc = 0;
        for (int i = -radius; i <= radius; ++i) acc += static_cast<uint64_t>(px(x + i, c)) * ww;
        acc += static_cast<uint64_t>(px(x - radius - 1, c) + px(x + radius + 1, c)) * fw;
        dst[static_cast<size_t>(x) * channels + c] = static_cast<uint8_t>(std::min<uint64_t>((acc + (1u << 23)) >> 24, 255));
      }
    }
  }
}

float GaussianBoxRadius(float radius, int passes) {
  const float sigma2 = radius * radius / passes;
  const float big_l = std::sqrt(12.0f * sigma2 + 1.0f);
  const float l = std::floor((big_l - 1.0f) / 2.0f);
  float a = (2 * l + 1) * (l * (l + 1) - 3 * sigma2);
  a /= 6 * (sigma2 - (l + 1) * (l + 1));
  return l + a;
}

}  // namespace

cv::Mat PilLuma(const cv::Mat& rgb) {
  CheckRgb(rgb, "PilLuma");
  cv::Mat luma(rgb.size(), CV_8U);
  for (int y = 0; y < rgb.rows; ++y) {
    const cv::Vec3b* src = rgb.ptr<cv::Vec3b>(y);
    uint8_t* dst = luma.ptr<uint8_t>(y);
    for (int x = 0; x < rgb.cols; ++x) {
      dst[x] = static_cast<uint8_t>((src[x][0] * 19595 + src[x][1] * 38470 + src[x][2] * 7471 + 0x8000) >> 16);
    }
  }
  return luma;
}

cv::Mat PilBlend(const cv::Mat& degenerate, const cv::Mat& image, double factor) {
  CheckRgb(image, "PilBlend");
  CheckRgb(degenerate, "PilBlend");
  GP_CHECK(degenerate.size() == image.size()) << "PilBlend: image sizes differ";
  const float alpha = static_cast<float>(factor);
  const bool extrapolate = !(alpha >= 0 && alpha <= 1);
  cv::Mat out(image.size(), CV_8UC3);
  for (int y = 0; y < image.rows; ++y) {
    const uint8_t* a = degenerate.ptr<uint8_t>(y);
    const uint8_t* b = image.ptr<uint8_t>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int i = 0; i < image.cols * 3; ++i) {
      const float v = static_cast<float>(a[i]) + alpha * static_cast<float>(static_cast<int>(b[i]) - a[i]);
      if (extrapolate) {
        o[i] = v <= 0.0f ? 0 : (v >= 255.0f ? 255 : static_cast<uint8_t>(v));
      } else {
        o[i] = static_cast<uint8_t>(std::clamp(v, 0.0f, 255.0f));
      }
    }
  }
  return out;
}

cv::Mat PilGaussianBlur(const cv::Mat& rgb, double radius) {
  CheckRgb(rgb, "PilGaussianBlur");
  GP_CHECK(radius >= 0) << "PilGaussianBlur: radius must be >= 0, got " << radius;
  cv::Mat out = rgb.clone();
  if (radius == 0) return out;
  constexpr int kPasses = 3;
  const float box = GaussianBoxRadius(static_cast<float>(radius), kPasses);
  for (int i = 0; i < kPasses; ++i) HorizontalBoxBlur(out, out, box);
  cv::Mat transposed = out.t();
  for (int i = 0; i < kPasses; ++i) HorizontalBoxBlur(transposed, transposed, box);
  out = transposed.t();
  return out;
}

cv::Mat PilSharpness(const cv::Mat& rgb, double factor) {
  CheckRgb(rgb, "PilSharpness");
  // ImageFilter.SMOOTH: Kernel((3, 3), (1, 1, 1, 1, 5, 1, 1, 1, 1), scale 13); border pixels copied.
  cv::Mat smooth = rgb.clone();
  for (int y = 1; y + 1 < rgb.rows; ++y) {
    for (int x = 1; x + 1 < rgb.cols; ++x) {
      for (int c = 0; c < 3; ++c) {
        float sum = 0;
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) sum += (dx == 0 && dy == 0 ? 5.0f : 1.0f) * rgb.at<cv::Vec3b>(y + dy, x + dx)[c];
        }
        const float v = sum / 13.0f + 0.5f;  // PIL Filter.c: ss * (1 / scale) + offset, rounded by +0.5
        smooth.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>(std::clamp(v, 0.0f, 255.0f));
      }
    }
  }
  return PilBlend(smooth, rgb, factor);
}

cv::Mat PilContrast(const cv::Mat& rgb, double factor) {
  CheckRgb(rgb, "PilContrast");
  const cv::Mat luma = PilLuma(rgb);
  const int mean = static_cast<int>(cv::mean(luma)[0] + 0.5);
  return PilBlend(cv::Mat(rgb.size(), CV_8UC3, cv::Scalar(mean, mean, mean)), rgb, factor);
}

cv::Mat PilBrightness(const cv::Mat& rgb, double factor) {
  CheckRgb(rgb, "PilBrightness");
  return PilBlend(cv::Mat::zeros(rgb.size(), CV_8UC3), rgb, factor);
}

cv::Mat PilColor(const cv::Mat& rgb, double factor) {
  CheckRgb(rgb, "PilColor");
  cv::Mat grey;
  cv::Mat channels[3];
  channels[0] = channels[1] = channels[2] = PilLuma(rgb);
  cv::merge(channels, 3, grey);
  return PilBlend(grey, rgb, factor);
}

cv::Mat AugmentColor(const cv::Mat& rgb, const ColorAugmentationOptions& options, std::mt19937_64& rng,
                     ColorAugmentationReport* report) {
  options.Check();
  CheckRgb(rgb, "AugmentColor");
  ColorAugmentationReport local;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * unit(rng); };
  cv::Mat out = rgb.clone();
  if (unit(rng) <= options.p_all) {
    local.applied = true;
    if (unit(rng) <= options.blur_p) {
      local.blur_radius = std::uniform_int_distribution<int>(options.blur_radius_min, options.blur_radius_max)(rng);
      out = PilGaussianBlur(out, local.blur_radius);
    }
    if (unit(rng) <= options.sharpness_p) {
      local.sharpness = uniform(options.sharpness_min, options.sharpness_max);
      out = PilSharpness(out, local.sharpness);
    }
    if (unit(rng) <= options.contrast_p) {
      local.contrast = uniform(options.contrast_min, options.contrast_max);
      out = PilContrast(out, local.contrast);
    }
    if (unit(rng) <= options.brightness_p) {
      local.brightness = uniform(options.brightness_min, options.brightness_max);
      out = PilBrightness(out, local.brightness);
    }
    if (unit(rng) <= options.color_p) {
      local.color = uniform(options.color_min, options.color_max);
      out = PilColor(out, local.color);
    }
  }
  if (report != nullptr) *report = local;
  return out;
}

}  // namespace gigapose
