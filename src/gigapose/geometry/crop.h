#pragma once

// The reference's CropResizePad (src/utils/crop.py; docs/REFERENCE.md §3.2), bit-exact:
//   1. crop the integer box [x1, x2) x [y1, y2);
//   2. s = target * (1 / max(w, h)) (float32, torch's scalar / tensor); nearest resize by scale factor s (output floor(w*s) x floor(h*s),
//      source index floorf(dst * (float)(1/s)), PyTorch's upsample_nearest rule);
//   3. if not square: centred zero padding to target (top = (target - h')//2, left = (target - w')//2);
//   4. a final nearest resize to exactly target x target by size (absorbs 223 -> 224; M ignores it).
//   crop_from_image = [[s, 0, left - s*x1], [0, s, top - s*y1], [0, 0, 1]] (float32 arithmetic).

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace gigapose {

// Integer pixel box with exclusive max corner: columns [x1, x2), rows [y1, y2).
struct BoxXyxy {
  int x1 = 0, y1 = 0, x2 = 0, y2 = 0;
  int width() const { return x2 - x1; }
  int height() const { return y2 - y1; }
  bool empty() const { return x2 <= x1 || y2 <= y1; }
};

// COCO/BOP xywh (floats allowed) -> integer xyxy by truncation, as the reference casts.
BoxXyxy BoxFromXywh(double x, double y, double w, double h);

// Tight box of the non-zero pixels of a single-channel mask (PIL getbbox); empty box if none.
BoxXyxy TightBox(const cv::Mat& mask);

struct CropTransform {
  BoxXyxy box;
  int target_size = 224;
  float scale = 1.0f;                 // s, float32 as the reference computes it
  int resized_width = 0;              // floor(w * s)
  int resized_height = 0;             // floor(h * s)
  int pad_left = 0, pad_top = 0;      // letterbox offsets (0 when the resized crop is square)
  Eigen::Matrix3d crop_from_image;    // the reference's M (values rounded to float32)
};

// Throws if the box is empty.
CropTransform ComputeCropResizePad(const BoxXyxy& box, int target_size = 224);

// Applies the transform to an image of any type/channels (pixels outside the image read as 0).
// Returns target_size x target_size of the same type.
cv::Mat ApplyCropResizePad(const cv::Mat& image, const CropTransform& transform);

// PyTorch nearest-neighbour source index (upsample_nearest, float arithmetic).
// `scale` is the requested output/input factor when given by scale factor, or <= 0 for "by size".
int NearestSourceIndex(int dst_index, int input_size, int output_size, double scale_factor);

}  // namespace gigapose
