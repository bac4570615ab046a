#pragma once

// Network input preparation (torch-free): masking, CropResizePad letterbox (geometry/crop.h) and the CLIP
// normalisation, as the reference does before F_ae and F_ist (docs/REFERENCE.md §3.2, §3.3;
// src/dataloader/train.py process_real, src/utils/crop.py, configs/data/transform.yaml).
//
//   rgb01 = rgb_uint8 / 255; m_rgb = rgb01 * mask; RGBA = [m_rgb, mask]   (float, full image)
//   crop  = ApplyCropResizePad(RGBA, ComputeCropResizePad(box))           (224 x 224 x 4)
//   input = (crop.rgb - mean) / std                                       (3 x 224 x 224, CHW float)
//
// Masked background and letterbox padding are 0 before normalisation, i.e. (-mean / std) after.

#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "gigapose/geometry/crop.h"

namespace gigapose {

struct ClipNormalization {
  std::array<float, 3> mean = {0.48145466f, 0.4578275f, 0.40821073f};   // configs/data/transform.yaml
  std::array<float, 3> std = {0.26862954f, 0.26130258f, 0.27577711f};
  void Check() const;  // every std > 0
};

// An RGB image (CV_8UC3, RGB order, or CV_32FC3 in [0, 1]) and a mask (CV_8UC1 0/non-zero, CV_32FC1 or
// CV_BOOL-like 0/1; empty = all ones) of the same size -> CV_32FC4 [rgb01 * mask, mask].
// Throws naming the sizes/types on a mismatch.
cv::Mat MaskedRgba(const cv::Mat& rgb, const cv::Mat& mask);

struct PreparedCrop {
  CropTransform transform;        // M = transform.crop_from_image (image pixels -> crop pixels)
  cv::Mat rgba;                   // target x target CV_32FC4: masked RGB in [0, 1] + mask (before normalisation)
  cv::Mat mask;                   // target x target CV_32FC1 0/1 (channel 3 of rgba)
  std::vector<float> chw;         // 3 x target x target, CLIP-normalised, row-major CHW: the network input
};

// MaskedRgba + CropResizePad + CLIP normalisation of one detection/template.
PreparedCrop PrepareCrop(const cv::Mat& rgb, const cv::Mat& mask, const BoxXyxy& box, int target_size = 224,
                         const ClipNormalization& norm = {});

// Normalises the first 3 channels of a float image (CV_32FC3 or CV_32FC4, values in [0, 1]) into CHW
// floats (3 x rows x cols) appended to `out`. Throws on another type.
void ClipNormalizeToChw(const cv::Mat& image, const ClipNormalization& norm, std::vector<float>* out);
std::vector<float> ClipNormalizeToChw(const cv::Mat& image, const ClipNormalization& norm = {});

// Same normalisation, returned as an HWC CV_32FC3 image (the cv::Mat form the networks also accept).
cv::Mat ClipNormalize(const cv::Mat& image, const ClipNormalization& norm = {});

// CV_32FC3 (HWC) -> CHW floats appended to `out`; checks type and, when > 0, the expected size.
void HwcToChw(const cv::Mat& image, int expected_size, std::vector<float>* out);

}  // namespace gigapose
