#include "gigapose/geometry/crop.h"

#include <algorithm>
#include <cmath>

#include "gigapose/util/check.h"

namespace gigapose {

BoxXyxy BoxFromXywh(double x, double y, double w, double h) {
  BoxXyxy box;
  box.x1 = static_cast<int>(x);
  box.y1 = static_cast<int>(y);
  box.x2 = static_cast<int>(x + w);
  box.y2 = static_cast<int>(y + h);
  return box;
}

BoxXyxy TightBox(const cv::Mat& mask) {
  GP_CHECK(mask.channels() == 1) << "TightBox expects a single-channel mask, got " << mask.channels() << " channels";
  const cv::Mat nonzero = mask.type() == CV_8U ? mask : cv::Mat(mask != 0);
  BoxXyxy box{mask.cols, mask.rows, 0, 0};
  for (int y = 0; y < nonzero.rows; ++y) {
    // Each row from both ends: its first and last non-zero pixel.
    const uchar* row = nonzero.ptr<uchar>(y);
    int first = 0;
    while (first < nonzero.cols && row[first] == 0) ++first;
    if (first == nonzero.cols) continue;
    int last = nonzero.cols - 1;
    while (row[last] == 0) --last;
    box.x1 = std::min(box.x1, first);
    box.x2 = std::max(box.x2, last + 1);
    box.y1 = std::min(box.y1, y);
    box.y2 = y + 1;
  }
  if (box.x2 <= box.x1) return BoxXyxy{};
  return box;
}

int NearestSourceIndex(int dst_index, int input_size, int output_size, double scale_factor) {
  if (output_size == input_size) return dst_index;
  if (output_size == 2 * input_size) return dst_index >> 1;
  const float scale = scale_factor > 0 ? static_cast<float>(1.0 / scale_factor)
                                       : static_cast<float>(input_size) / static_cast<float>(output_size);
  const float src = std::floor(static_cast<float>(dst_index) * scale);
  return std::min(static_cast<int>(src), input_size - 1);
}

CropTransform ComputeCropResizePad(const BoxXyxy& box, int target_size) {
  GP_CHECK(!box.empty()) << "cannot crop an empty box [" << box.x1 << ", " << box.y1 << ", " << box.x2 << ", "
                         << box.y2 << "]";
  GP_CHECK(target_size > 0) << "target size must be positive, got " << target_size;
  CropTransform t;
  t.box = box;
  t.target_size = target_size;
  const int w = box.width(), h = box.height();
  // The reference computes `target_size / box_size` with a python int over an int32 tensor, which torch
  // evaluates as target * reciprocal(size) in float32 (crop.pt image_0: 224 * (1/287) = 0.78048784, one ulp
  // above 224/287 = 0.78048778, and then floor(287 * s) = 224 rows, not 223).
  t.scale = static_cast<float>(target_size) * (1.0f / static_cast<float>(std::max(w, h)));
  const double s = static_cast<double>(t.scale);
  t.resized_width = static_cast<int>(std::floor(static_cast<double>(w) * s));
  t.resized_height = static_cast<int>(std::floor(static_cast<double>(h) * s));
  if (t.resized_width != t.resized_height) {
    t.pad_top = std::max((target_size - t.resized_height) / 2, 0);
    t.pad_left = std::max((target_size - t.resized_width) / 2, 0);
  }
  const float tx = static_cast<float>(t.pad_left) - t.scale * static_cast<float>(box.x1);
  const float ty = static_cast<float>(t.pad_top) - t.scale * static_cast<float>(box.y1);
  t.crop_from_image << s, 0, tx, 0, s, ty, 0, 0, 1;
  return t;
}

cv::Mat ApplyCropResizePad(const cv::Mat& image, const CropTransform& t) {
  const int target = t.target_size;
  const size_t pixel_bytes = image.elemSize();
  // Stage 2+3: the letterboxed canvas (padded width/height).
  const bool padded = t.resized_width != t.resized_height;
  const int canvas_w = padded ? std::max(target, t.resized_width) : t.resized_width;
  const int canvas_h = padded ? std::max(target, t.resized_height) : t.resized_height;
  cv::Mat canvas = cv::Mat::zeros(canvas_h, canvas_w, image.type());
  const int w = t.box.width(), h = t.box.height();
  for (int y = 0; y < t.resized_height; ++y) {
    const int sy = t.box.y1 + NearestSourceIndex(y, h, t.resized_height, t.scale);
    if (sy < 0 || sy >= image.rows) continue;
    uchar* out_row = canvas.ptr<uchar>(y + t.pad_top);
    const uchar* in_row = image.ptr<uchar>(sy);
    for (int x = 0; x < t.resized_width; ++x) {
      const int sx = t.box.x1 + NearestSourceIndex(x, w, t.resized_width, t.scale);
      if (sx < 0 || sx >= image.cols) continue;
      std::copy_n(in_row + sx * pixel_bytes, pixel_bytes, out_row + (x + t.pad_left) * pixel_bytes);
    }
  }
  // Stage 4: nearest resize by size to exactly target x target.
  cv::Mat out(target, target, image.type());
  for (int y = 0; y < target; ++y) {
    const int sy = NearestSourceIndex(y, canvas_h, target, -1);
    const uchar* in_row = canvas.ptr<uchar>(sy);
    uchar* out_row = out.ptr<uchar>(y);
    for (int x = 0; x < target; ++x) {
      const int sx = NearestSourceIndex(x, canvas_w, target, -1);
      std::copy_n(in_row + sx * pixel_bytes, pixel_bytes, out_row + x * pixel_bytes);
    }
  }
  return out;
}

}  // namespace gigapose
