#include "gigapose/pipeline/network_backend.h"

#include "gigapose/nn/preprocess.h"
#include "gigapose/util/check.h"

namespace gigapose {

NetworkBackend::NetworkBackend(const std::string& weights_path, const NetworkOptions& options)
    : networks_(GigaPoseNetworks::Load(weights_path, options)) {}

NetworkBackend::NetworkBackend(std::unique_ptr<GigaPoseNetworks> networks) : networks_(std::move(networks)) {
  GP_CHECK(networks_ != nullptr) << "NetworkBackend needs networks";
}

std::vector<float> NetworkBackend::NormalizedChw(const std::vector<CropInput>& crops) const {
  std::vector<float> chw;
  chw.reserve(crops.size() * 3 * kCropSize * kCropSize);
  for (const CropInput& crop : crops) {
    GP_CHECK(crop.rgb.type() == CV_32FC3 && crop.rgb.rows == kCropSize && crop.rgb.cols == kCropSize)
        << "network input crops must be 224x224 CV_32FC3, got " << crop.rgb.cols << "x" << crop.rgb.rows;
    ClipNormalizeToChw(crop.rgb, ClipNormalization(), &chw);
  }
  return chw;
}

std::vector<float> NetworkBackend::AeFeatures(const std::vector<CropInput>& crops) {
  GP_CHECK(networks_->has_ae()) << "the weight file has no F_ae network";
  if (crops.empty()) return {};
  const std::vector<float> chw = NormalizedChw(crops);
  return networks_->AeFeatures(chw.data(), static_cast<int>(crops.size())).data;
}

std::vector<float> NetworkBackend::AeFeaturesOnGrid(const std::vector<CropInput>& crops, int grid) {
  GP_CHECK(networks_->has_ae()) << "the weight file has no F_ae network";
  if (crops.empty()) return {};
  const std::vector<float> chw = NormalizedChw(crops);
  return networks_->AeFeaturesOnGrid(chw.data(), static_cast<int>(crops.size()), grid).data;
}

std::vector<float> NetworkBackend::IstFeatures(const std::vector<CropInput>& crops) {
  GP_CHECK(networks_->has_ist()) << "the weight file has no F_ist network";
  if (crops.empty()) return {};
  const std::vector<float> chw = NormalizedChw(crops);
  return networks_->IstFeatures(chw.data(), static_cast<int>(crops.size())).data;
}

void NetworkBackend::Regress(const float* query_ist, const float* template_ist, std::vector<PatchMatch>* matches,
                             const RegressionContext&) {
  networks_->RegressInferenceBatch({RegressionMaps{query_ist, template_ist, kPatchGrid, kPatchGrid, matches}});
}

void NetworkBackend::RegressBatch(const std::vector<RegressionJob>& jobs) {
  std::vector<RegressionMaps> maps;
  for (const RegressionJob& job : jobs) {
    maps.push_back(RegressionMaps{job.query_ist, job.template_ist, kPatchGrid, kPatchGrid, job.matches});
  }
  networks_->RegressInferenceBatch(maps);
}

}  // namespace gigapose
