#include "gigapose/pipeline/oracle_backend.h"

#include <cmath>
#include <sstream>

#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/sim2.h"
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

std::vector<float> OracleBackend::AeFeatures(const std::vector<CropInput>& crops) {
  const int dim = options_.ae_dim, half = dim / 2;
  std::vector<float> features(crops.size() * dim * 256, 0.0f);
  const float norm = 1.0f / std::sqrt(static_cast<float>(half));
  for (size_t n = 0; n < crops.size(); ++n) {
    const CropInput& crop = crops[n];
    GP_CHECK(crop.xyz.type() == CV_32FC3 && crop.xyz.rows == 224 && crop.xyz.cols == 224 &&
             crop.mask.type() == CV_8U && crop.mask.rows == 224 && crop.mask.cols == 224)
        << "the oracle backend needs 224x224 CV_32FC3 object-coordinate maps and CV_8U masks";
    GP_CHECK(crop.cam_from_obj.has_value()) << "the oracle backend needs the camera pose of every crop";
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

std::vector<PairPrediction> OracleBackend::Regress(const float*, const float*, const std::vector<PatchCorrespondence>& pairs,
                                                   const RegressionContext& context) {
  GP_CHECK(context.query_cam_from_obj.has_value()) << "the oracle backend needs the query's ground-truth pose";
  const Rigid3d& query_pose = *context.query_cam_from_obj;
  const double z_t = context.template_cam_from_obj.translation.z();
  const double z_q = query_pose.translation.z();
  const double s_q = SimilarityScale(context.query_crop_from_image);
  const double s_t = SimilarityScale(context.template_crop_from_image);
  const double scale = (z_t / z_q) * (s_q / s_t) * (context.query_camera.fx / context.template_camera.fx);
  const double theta = InplaneAngleZxy(query_pose.rotation, context.template_cam_from_obj.rotation);
  PairPrediction prediction;
  prediction.scale = static_cast<float>(scale);
  prediction.cos = static_cast<float>(std::cos(theta));
  prediction.sin = static_cast<float>(std::sin(theta));
  return std::vector<PairPrediction>(pairs.size(), prediction);
}

}  // namespace gigapose
