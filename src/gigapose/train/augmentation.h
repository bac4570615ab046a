#pragma once

// Colour augmentation of the full query image (docs/REFERENCE.md §9.4; configs/data/transform.yaml,
// src/megapose/datasets/augmentations.py), on cv::Mat RGB uint8, with PIL semantics. Torch-free.
//
// With probability `p_all` (0.8) the whole list runs, in this order, each item with its own probability
// (the reference draws random.random() <= p):
//   GaussianBlur  radius randint[1, 3]  p 0.4   (PillowBlur: ImageFilter.GaussianBlur(radius))
//   Sharpness     factor U[0, 50]       p 0.3   (ImageEnhance.Sharpness)
//   Contrast      factor U[0.2, 50]     p 0.3   (ImageEnhance.Contrast)
//   Brightness    factor U[0.1, 6]      p 0.5   (ImageEnhance.Brightness)
//   Color         factor U[0, 20]       p 0.3   (ImageEnhance.Color)
//
// PIL's ImageEnhance blends the image with a "degenerate" image: out = Image.blend(degenerate, image, f)
// = degenerate + f * (image - degenerate) per channel, computed in float; PIL's Blend.c truncates toward
// zero, and clips to [0, 255] when f is outside [0, 1]. The degenerate images:
//   Brightness: black;
//   Color:      the luma L = (19595 R + 38470 G + 7471 B + 32768) >> 16 (PIL convert("L")) in all channels;
//   Contrast:   a constant grey int(mean(L) + 0.5) (ImageStat mean of the L image);
//   Sharpness:  ImageFilter.SMOOTH (3x3 kernel [1 1 1; 1 5 1; 1 1 1] / 13, rounded; PIL keeps the 1-pixel
//               image border unfiltered).
// GaussianBlur follows PIL's BoxBlur.c: 3 passes of an "extended" box blur per axis (horizontal passes,
// then vertical), box radius r = l + a from sigma^2 = radius^2 / 3 (Gwosdek et al.), 24-bit fixed-point
// weights (ww = 2^24 / (2r + 1) for the 2l + 1 inner taps, fw = (2^24 - (2l + 1) ww) / 2 for the two
// outer ones), edge pixels repeated, each pass rounded to uint8.

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace gigapose {

struct ColorAugmentationOptions {
  double p_all = 0.8;                  // transform.yaml: the whole list runs with p 0.8
  double blur_p = 0.4;                 // PillowBlur(p=0.4, factor_interval=(1, 3))
  int blur_radius_min = 1, blur_radius_max = 3;
  double sharpness_p = 0.3;            // PillowSharpness(p=0.3, factor_interval=(0., 50.))
  double sharpness_min = 0.0, sharpness_max = 50.0;
  double contrast_p = 0.3;             // PillowContrast(p=0.3, factor_interval=(0.2, 50.))
  double contrast_min = 0.2, contrast_max = 50.0;
  double brightness_p = 0.5;           // PillowBrightness(p=0.5, factor_interval=(0.1, 6.0))
  double brightness_min = 0.1, brightness_max = 6.0;
  double color_p = 0.3;                // PillowColor(p=0.3, factor_interval=(0., 20.))
  double color_min = 0.0, color_max = 20.0;
  void Check() const;
};

// What was applied (for logs and tests); factor < 0 / radius 0 = not applied.
struct ColorAugmentationReport {
  bool applied = false;  // the p_all draw passed
  int blur_radius = 0;
  double sharpness = -1, contrast = -1, brightness = -1, color = -1;
  std::string ToString() const;
};

// The single operations (RGB CV_8UC3 in, same out; throw on another type).
cv::Mat PilGaussianBlur(const cv::Mat& rgb, double radius);
cv::Mat PilSharpness(const cv::Mat& rgb, double factor);
cv::Mat PilContrast(const cv::Mat& rgb, double factor);
cv::Mat PilBrightness(const cv::Mat& rgb, double factor);
cv::Mat PilColor(const cv::Mat& rgb, double factor);
// Image.blend(degenerate, image, factor) with PIL's truncation/clipping (both CV_8UC3 of one size).
cv::Mat PilBlend(const cv::Mat& degenerate, const cv::Mat& image, double factor);
// PIL convert("L") of an RGB image: CV_8U.
cv::Mat PilLuma(const cv::Mat& rgb);

// Runs the list on `rgb` (CV_8UC3 RGB) with the random draws taken from `rng` in a fixed order (seeded runs
// are reproducible).
cv::Mat AugmentColor(const cv::Mat& rgb, const ColorAugmentationOptions& options, std::mt19937_64& rng,
                     ColorAugmentationReport* report = nullptr);

}  // namespace gigapose
