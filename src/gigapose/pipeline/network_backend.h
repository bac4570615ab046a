#pragma once

// The trained networks (nn/gigapose_networks.h) as a FeatureBackend: CLIP normalisation of the crops, F_ae,
// F_ist and the regression heads (inference path: raw (cos, sin)).

#include <algorithm>
#include <memory>
#include <string>

#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/pipeline/feature_backend.h"

namespace gigapose {

class NetworkBackend : public FeatureBackend {
 public:
  // Throws naming the file for a bad weight file (see GigaPoseNetworks::Load).
  NetworkBackend(const std::string& weights_path, const NetworkOptions& options);
  explicit NetworkBackend(std::unique_ptr<GigaPoseNetworks> networks);

  std::string Id() const override { return networks_->weights_hash(); }
  std::string Description() const override { return networks_->Description(); }
  int AeDim() const override { return networks_->ae_dim(); }
  int IstDim() const override { return networks_->ist_dim(); }
  int RecommendedQueryRotations() const override { return networks_->recommended_query_rotations(); }
  int RecommendedCanonicalInplane() const override { return networks_->recommended_canonical_inplane(); }
  bool RecommendedCoarseImprovements() const override { return networks_->recommended_coarse_improvements(); }
  int RecommendedAngleSearch() const override { return networks_->recommended_angle_search(); }
  bool RunsInBf16() const override { return networks_->options().bf16; }
  bool NeedsObjectCoordinates() const override { return false; }  // the networks see RGB only

  std::vector<float> AeFeatures(const std::vector<CropInput>& crops) override;
  std::vector<float> AeFeaturesOnGrid(const std::vector<CropInput>& crops, int grid) override;
  std::vector<float> IstFeatures(const std::vector<CropInput>& crops) override;
  void Regress(const float* query_ist, const float* template_ist, std::vector<PatchMatch>* matches,
               const RegressionContext& context) override;
  void RegressBatch(const std::vector<RegressionJob>& jobs) override;
  int ConcurrentTasks() const override { return std::max(1, networks_->inter_op_workers()); }
  void RunConcurrently(const std::vector<std::function<void()>>& tasks) override { networks_->RunConcurrently(tasks); }

  const GigaPoseNetworks& networks() const { return *networks_; }

 private:
  std::vector<float> NormalizedChw(const std::vector<CropInput>& crops) const;
  std::unique_ptr<GigaPoseNetworks> networks_;
};

}  // namespace gigapose
