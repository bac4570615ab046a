#pragma once

// The oracle feature backend: a stand-in for trained networks that makes the geometric chain testable.
//
// F_ae (oracle): for each patch, the object-surface point p (mm, object frame) under the patch centre
// (crop pixel (14 col + 7, 14 row + 7); the mean of the patch's valid points if the centre is empty) and the
// direction v from which it is seen (object frame: p minus the camera centre, normalised) are encoded with
// random Fourier features phi(x) = [cos(w_k . x + b_k), sin(w_k . x + b_k)] / sqrt(D/2) of x = [p / sigma_p,
// v / sigma_v], w_k ~ N(0, I), so <phi(x), phi(y)> ~ exp(-|p - q|^2 / (2 sigma_p^2) - |v - u|^2 / (2 sigma_v^2)).
// Like F_ae is meant to be, they are invariant to in-plane rotation (rolling the camera about its axis does not
// move p or v) and nearly to scale (distance changes v only by perspective), while they tell out-of-plane
// viewpoints apart (through v), as appearance does. sigma_p = `sigma_fraction` x object diameter.
// Empty patches get zero features (they are masked anyway). Rendered crops (templates, the refiner's renders) carry
// their xyz maps and poses; a query crop does not: the oracle takes the query's ground truth from SetQuery (the
// full-image object coordinates and pose) and crops it with the crop's own transform.
//
// F_ist + heads (oracle): the ground-truth relative scale and in-plane angle of the query w.r.t. the candidate
// template (docs/REFERENCE.md §5.2, get_relative_scale_inplane):
//   s = (z_T / z_Q) * (s_Q / s_T) * (f_Q / f_T),   theta = InplaneAngleZxy(R_Q, R_T),
// with s_X = |M_X[:2, 0]| the crop scales and f = fx, from the query pose given to SetQuery.

#include <optional>
#include <random>

#include <opencv2/core.hpp>

#include "gigapose/pipeline/feature_backend.h"

namespace gigapose {

struct OracleBackendOptions {
  int ae_dim = 512;              // feature dimension (even)
  double sigma_fraction = 1.0 / 24;  // point kernel width / diameter: a neighbouring patch (~d/16) scores < 0.5
  double view_sigma = 0.2;       // viewing-direction kernel width (unit-vector distance, ~11 deg)
  uint32_t seed = 1234;          // random Fourier feature draw
  void Check() const;
};

class OracleBackend : public FeatureBackend {
 public:
  OracleBackend(double diameter_mm, const OracleBackendOptions& options = OracleBackendOptions());

  std::string Id() const override { return "oracle"; }
  std::string Description() const override;
  int AeDim() const override { return options_.ae_dim; }
  int IstDim() const override { return 1; }

  // The ground truth of the query estimated next: H x W CV_32FC3 object coordinates (mm, 0 = background) of the
  // query image and the query pose (mm). Throws on a wrong type.
  void SetQuery(const cv::Mat& xyz, const Rigid3d& cam_from_obj);

  std::vector<float> AeFeatures(const std::vector<CropInput>& crops) override;
  // No image features are needed: returns zeros [N, 1, 16, 16].
  std::vector<float> IstFeatures(const std::vector<CropInput>& crops) override;
  void Regress(const float* query_ist, const float* template_ist, std::vector<PatchMatch>* matches,
               const RegressionContext& context) override;

 private:
  cv::Mat query_xyz_;
  std::optional<Rigid3d> query_pose_;
  OracleBackendOptions options_;
  double diameter_mm_;
  std::vector<Eigen::Matrix<double, 6, 1>> frequencies_;  // ae_dim / 2
  std::vector<double> phases_;
};

}  // namespace gigapose
