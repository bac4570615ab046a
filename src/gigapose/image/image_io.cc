#include "gigapose/image/image_io.h"

#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

cv::Mat ReadImageRgb(const std::string& path) {
  GP_CHECK(FileExists(path)) << "image '" << path << "' does not exist";
  cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  GP_CHECK(!image.empty()) << "cannot read image '" << path << "' (not an image OpenCV can decode)";
  cv::cvtColor(image, image, cv::COLOR_BGR2RGB);
  return image;
}

cv::Mat ReadMask(const std::string& path) {
  GP_CHECK(FileExists(path)) << "mask '" << path << "' does not exist";
  cv::Mat mask = cv::imread(path, cv::IMREAD_GRAYSCALE);
  GP_CHECK(!mask.empty()) << "cannot read mask '" << path << "'";
  cv::Mat binary = (mask != 0) / 255;  // 0/1
  return binary;
}

void WriteImageRgb(const std::string& path, const cv::Mat& rgb) {
  GP_CHECK(!rgb.empty() && rgb.type() == CV_8UC3) << "WriteImageRgb('" << path << "'): expected a non-empty RGB CV_8UC3 image";
  const size_t dot = path.find_last_of('.');
  GP_CHECK(dot != std::string::npos && path.find('/', dot) == std::string::npos)
      << "WriteImageRgb: '" << path << "' has no file extension (.png, .jpg)";
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  std::vector<uchar> bytes;
  GP_CHECK(cv::imencode(path.substr(dot), bgr, bytes)) << "cannot encode image '" << path << "' (extension?)";
  WriteBinaryFile(path, bytes.data(), bytes.size());
}

}  // namespace gigapose
