#include "gigapose/train/validation.h"

#include <gtest/gtest.h>

#include "gigapose/nn/ae_net.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

TEST(Validation, RunsOnHeldOutYcbvModelsWithMetricsInRange) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/models/ycbv");
  ValidationOptions options;
  options.models_dir = testing::SharedPath("data/models/ycbv");
  options.max_objects = 1;
  options.queries_per_object = 3;
  const std::vector<TriangleMesh> meshes = LoadValidationMeshes(options);
  ASSERT_EQ(meshes.size(), 1u);
  const double diagonal = (meshes[0].MaxCorner() - meshes[0].MinCorner()).norm();
  EXPECT_GT(diagonal, 50.0);  // metres were converted to mm
  EXPECT_LT(diagonal, 400.0);
  torch::manual_seed(0);
  DinoVisionTransformer ae(AeNetArchitecture::Preset("vit_tiny"));
  ae->InitRandom();
  IstNetArchitecture ist_arch;
  ist_arch.initial_dim = 16;
  ist_arch.block_dims = {16, 24, 32, 48};
  ist_arch.descriptor_size = 32;
  ist_arch.hidden_dim = 32;
  IstNet ist(ist_arch);
  ist->InitRandom();
  ae->train(true);
  PairSamplerOptions sampler;
  sampler.width = 320;
  sampler.height = 240;
  sampler.fx_min = 250;
  sampler.fx_max = 500;
  sampler.object_size_min_px = 80;
  sampler.object_size_max_px = 150;
  sampler.max_offset_px = 40;
  const ValidationReport report = Validate(*ae, ist, meshes, sampler, options);
  EXPECT_EQ(report.num_queries, 3);
  EXPECT_GE(report.accuracy_20deg, 0.0);
  EXPECT_LE(report.accuracy_20deg, report.accuracy_40deg);
  EXPECT_LE(report.accuracy_40deg, 1.0);
  EXPECT_GE(report.median_inplane_error_deg, 0.0);
  EXPECT_LE(report.median_inplane_error_deg, 180.0);
  EXPECT_GE(report.median_scale_error, 0.0);
  EXPECT_TRUE(ae->is_training());  // restored
  EXPECT_TRUE(ist->is_training());
  ValidationOptions bad = options;
  bad.models_dir = "/nonexistent";
  EXPECT_THROW(LoadValidationMeshes(bad), gigapose::Error);
}

}  // namespace
}  // namespace gigapose
