#include "gigapose/pipeline/feature_backend.h"

#include "gigapose/util/check.h"

namespace gigapose {

CropInput CropInputFromRgba(const cv::Mat& rgba) {
  GP_CHECK(rgba.type() == CV_32FC4) << "CropInputFromRgba: expects CV_32FC4, got type " << rgba.type();
  CropInput input;
  cv::Mat channels[4];
  cv::split(rgba, channels);
  cv::merge(channels, 3, input.rgb);
  channels[3].convertTo(input.mask, CV_8U);
  return input;
}

std::vector<float> FeatureBackend::AeFeaturesOnGrid(const std::vector<CropInput>&, int grid) {
  GP_CHECK(false) << "the feature backend '" << Id() << "' has no F_ae on a " << grid << " x " << grid
                  << " grid (angle_search needs the network backend with a resnet F_ae)";
  return {};
}

void FeatureBackend::RegressBatch(const std::vector<RegressionJob>& jobs) {
  for (const RegressionJob& job : jobs) Regress(job.query_ist, job.template_ist, job.matches, job.context);
}

void FeatureBackend::RunConcurrently(const std::vector<std::function<void()>>& tasks) {
  for (const std::function<void()>& task : tasks) task();
}

bool PatchSurfacePoint(const cv::Mat& mask, const cv::Mat* xyz, int row, int col, Eigen::Vector2d* pixel,
                       Eigen::Vector3d* point) {
  const int cy = kPatchSize * row + kPatchSize / 2, cx = kPatchSize * col + kPatchSize / 2;
  if (mask.at<uint8_t>(cy, cx)) {
    *pixel = Eigen::Vector2d(cx, cy);
    if (xyz) {
      const cv::Vec3f p = xyz->at<cv::Vec3f>(cy, cx);
      *point = Eigen::Vector3d(p[0], p[1], p[2]);
    }
    return true;
  }
  Eigen::Vector2d pixel_sum = Eigen::Vector2d::Zero();
  Eigen::Vector3d point_sum = Eigen::Vector3d::Zero();
  int count = 0;
  for (int y = kPatchSize * row; y < kPatchSize * (row + 1); ++y) {
    for (int x = kPatchSize * col; x < kPatchSize * (col + 1); ++x) {
      if (!mask.at<uint8_t>(y, x)) continue;
      pixel_sum += Eigen::Vector2d(x, y);
      if (xyz) {
        const cv::Vec3f p = xyz->at<cv::Vec3f>(y, x);
        point_sum += Eigen::Vector3d(p[0], p[1], p[2]);
      }
      ++count;
    }
  }
  if (count == 0) return false;
  *pixel = pixel_sum / count;
  if (xyz) *point = point_sum / count;
  return true;
}

}  // namespace gigapose
