#pragma once

// Test and benchmark helper (header-only): a FeatureBackend whose features are zeros, so that onboarding's
// rendering and cropping run without networks.

#include <string>
#include <vector>

#include "gigapose/pipeline/feature_backend.h"

namespace gigapose::testing {

// F_ae and F_ist of dimension 1, all zeros. `needs_xyz` = NeedsObjectCoordinates: true makes onboarding compute
// the object coordinates of every crop pixel (as for the oracle), false only at the patch points (as for the
// networks).
class ZeroBackend : public FeatureBackend {
 public:
  explicit ZeroBackend(bool needs_xyz = true) : needs_xyz_(needs_xyz) {}
  bool NeedsObjectCoordinates() const override { return needs_xyz_; }
  std::string Id() const override { return "zero"; }
  std::string Description() const override { return "zeros"; }
  int AeDim() const override { return 1; }
  int IstDim() const override { return 1; }
  std::vector<float> AeFeatures(const std::vector<CropInput>& crops) override { return Zeros(crops.size()); }
  std::vector<float> IstFeatures(const std::vector<CropInput>& crops) override { return Zeros(crops.size()); }
  void Regress(const float*, const float*, std::vector<PatchMatch>*, const RegressionContext&) override {}

 private:
  static std::vector<float> Zeros(size_t n) { return std::vector<float>(n * kPatchCount, 0.0f); }
  bool needs_xyz_;
};

}  // namespace gigapose::testing
