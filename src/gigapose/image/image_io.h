#pragma once

// Image files, the one place where pictures are read and written: the library keeps images in RGB order (cv::Mat),
// OpenCV's codecs work in BGR, so the conversion happens here. Every function throws gigapose::Error naming the
// path.

#include <string>

#include <opencv2/core.hpp>

namespace gigapose {

// Reads an 8-bit RGB image (converted from BGR; grey images are expanded to 3 channels): H x W CV_8UC3.
cv::Mat ReadImageRgb(const std::string& path);

// Reads a mask (any 8-bit image; non-zero = object) as H x W CV_8U {0, 1}.
cv::Mat ReadMask(const std::string& path);

// Writes an RGB CV_8UC3 picture, encoded by the path's extension (.png, .jpg), atomically (a reader never
// sees half a file: plots are rewritten while a run is watched).
void WriteImageRgb(const std::string& path, const cv::Mat& rgb);

}  // namespace gigapose
