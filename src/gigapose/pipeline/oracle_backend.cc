#include "gigapose/pipeline/oracle_backend.h"

#include <cmath>
#include <sstream>

#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/sim2.h"
#include <opencv2/imgproc.hpp>

#include "gigapose/util/check.h"

namespace gigapose {

void OracleBackendOptions::Check() const {
  GP_CHECK(ae_dim >= 2 && ae_dim % 2 == 0) << "oracle ae_dim must be even and >= 2, got " << ae_dim;
  GP_CHECK(sigma_fraction > 0) << "oracle sigma_fraction must be positive, got " << sigma_fraction;
  GP_CHECK(view_sigma > 0) << "oracle view_sigma must be positive, got " << view_sigma;
}

OracleBackend::OracleBackend(double diameter_mm, const OracleBackendOptions& options)
    : options_(options), diameter_mm_(diameter_mm) {
  options_.Check();
  GP_CHECK(diameter_mm > 0) << "oracle backend needs the object diameter (mm), got " << diameter_mm;
  std::mt19937 rng(options_.seed);
  const double sigma_p = options_.sigma_fraction * diameter_mm;
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> phase(0.0, 2 * M_PI);
  for (int k = 0; k < options_.ae_dim / 2; ++k) {
    Eigen::Matrix<double, 6, 1> w;
    for (int i = 0; i < 3; ++i) w[i] = normal(rng) / sigma_p;
    for (int i = 3; i < 6; ++i) w[i] = normal(rng) / options_.view_sigma;
    frequencies_.push_back(w);
    phases_.push_back(phase(rng));
  }
}

std::string OracleBackend::Description() const {
  std::ostringstream out;
  out << "oracle: random Fourier features of surface points and viewing directions (D=" << options_.ae_dim
      << ", sigma_p=" << options_.sigma_fraction << " x diameter, sigma_v=" << options_.view_sigma
      << ") + ground-truth scale/in-plane";
  return out.str();
}

void OracleBackend::SetQuery(const cv::Mat& xyz, const Rigid3d& cam_from_obj) {
  GP_CHECK(xyz.type() == CV_32FC3 && !xyz.empty()) << "OracleBackend::SetQuery needs a CV_32FC3 coordinate map";
  query_xyz_ = xyz;
  query_pose_ = cam_from_obj;
}

std::vector<float> OracleBackend::AeFeatures(const std::vector<CropInput>& crops) {
  const int dim = options_.ae_dim, half = dim / 2;
  std::vector<float> features(crops.size() * dim * 256, 0.0f);
  const float norm = 1.0f / std::sqrt(static_cast<float>(half));
  for (size_t n = 0; n < crops.size(); ++n) {
    CropInput crop = crops[n];
    if (crop.xyz.empty()) {  // a query crop: the ground truth of SetQuery, cropped as the crop was
      GP_CHECK(query_pose_.has_value()) << "the oracle backend needs the query's ground truth (SetQuery)";
      if (crop.reference_crop) {
        crop.xyz = ApplyCropResizePad(query_xyz_, *crop.reference_crop);
      } else {
        const Eigen::Matrix3d& m = crop.crop_from_image;
        const cv::Mat affine = (cv::Mat_<double>(2, 3) << m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2));
        cv::warpAffine(query_xyz_, crop.xyz, affine, cv::Size(224, 224), cv::INTER_NEAREST, cv::BORDER_CONSTANT);
      }
      crop.cam_from_obj = *query_pose_;
    }
    GP_CHECK(crop.xyz.type() == CV_32FC3 && crop.xyz.rows == 224 && crop.xyz.cols == 224 &&
             crop.mask.type() == CV_8U && crop.mask.rows == 224 && crop.mask.cols == 224)
        << "the oracle backend needs 224x224 CV_32FC3 object-coordinate maps and CV_8U masks";
    GP_CHECK(crop.cam_from_obj.has_value()) << "the oracle backend needs the camera pose of every rendered crop";
    const Eigen::Vector3d camera_in_obj = crop.cam_from_obj->Inverse().translation;
    float* out = features.data() + n * dim * 256;
    for (int row = 0; row < 16; ++row) {
      for (int col = 0; col < 16; ++col) {
        Eigen::Vector3d point;
        Eigen::Vector2d pixel;
        if (!PatchSurfacePoint(crop.mask, &crop.xyz, row, col, &pixel, &point)) continue;
        const int patch = row * 16 + col;
        Eigen::Matrix<double, 6, 1> x;
        x << point, (point - camera_in_obj).normalized();
        for (int k = 0; k < half; ++k) {
          const double arg = frequencies_[k].dot(x) + phases_[k];
          out[(2 * k) * 256 + patch] = norm * static_cast<float>(std::cos(arg));
          out[(2 * k + 1) * 256 + patch] = norm * static_cast<float>(std::sin(arg));
        }
      }
    }
  }
  return features;
}

std::vector<float> OracleBackend::IstFeatures(const std::vector<CropInput>& crops) {
  return std::vector<float>(crops.size() * 256, 0.0f);
}

void OracleBackend::Regress(const float*, const float*, std::vector<PatchMatch>* matches,
                            const RegressionContext& context) {
  GP_CHECK(query_pose_.has_value()) << "the oracle backend needs the query's ground-truth pose (SetQuery)";
  const Rigid3d& query_pose = *query_pose_;
  const double z_t = context.template_cam_from_obj.translation.z();
  const double z_q = query_pose.translation.z();
  const double s_q = SimilarityScale(context.query_crop_from_image);
  const double s_t = SimilarityScale(context.template_crop_from_image);
  const double scale = (z_t / z_q) * (s_q / s_t) * (context.query_camera.fx / context.template_camera.fx);
  // The in-plane angle of the (possibly rotated) query crop: the query rotation seen through the crop's rotation.
  const Eigen::Matrix2d crop_rotation = context.query_crop_from_image.topLeftCorner<2, 2>() / s_q;
  const double crop_angle = std::atan2(crop_rotation(1, 0), crop_rotation(0, 0));
  const double theta = InplaneAngleZxy(query_pose.rotation, context.template_cam_from_obj.rotation) + crop_angle;
  for (PatchMatch& m : *matches) {
    m.scale = static_cast<float>(scale);
    m.cos = static_cast<float>(std::cos(theta));
    m.sin = static_cast<float>(std::sin(theta));
  }
}

}  // namespace gigapose
