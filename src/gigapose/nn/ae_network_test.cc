#include "gigapose/nn/ae_network.h"

#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/nn/weight_file.h"
#include "gigapose/util/check.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

AeNetArchitecture SmallResNet() {
  AeNetArchitecture a;
  a.type = "resnet";
  a.embed_dim = 24;
  a.initial_dim = 8;
  a.block_dims = {8, 12, 16, 24};
  return a;
}

TEST(ResNetAe, GivesNormalisedSixteenBySixteenFeaturesAndTheExpectedTensors) {
  torch::manual_seed(0);
  auto net = MakeAeNetwork(SmallResNet());
  net->InitRandom();
  net->eval();
  const torch::Tensor f = net->AeFeatures(torch::randn({2, 3, 224, 224}));
  ASSERT_EQ(f.sizes(), (std::vector<int64_t>{2, 24, 16, 16}));
  EXPECT_TRUE(torch::allclose(f.norm(2, 1), torch::ones({2, 16, 16}), 1e-5, 1e-5));
  // Every parameter and buffer is one of ExpectedTensors, with its shape, and vice versa.
  std::map<std::string, std::vector<int64_t>> have;
  for (const auto& p : net->named_parameters()) have[p.key()] = p.value().sizes().vec();
  for (const auto& b : net->named_buffers()) have[b.key()] = b.value().sizes().vec();
  const std::vector<TensorSpec> expected = ExpectedTensors(SmallResNet());
  ASSERT_EQ(have.size(), expected.size());
  for (const TensorSpec& spec : expected) {
    ASSERT_TRUE(have.count(spec.name)) << spec.name;
    EXPECT_EQ(have[spec.name], spec.shape) << spec.name;
  }
  EXPECT_GT(NumParameters(SmallResNet()), 0);
  EXPECT_GT(ForwardFlops(SmallResNet()), 0);
}

TEST(ResNetAe, ArchitectureJsonRoundTripsAndRejectsBadValues) {
  const AeNetArchitecture a = SmallResNet();
  const AeNetArchitecture b = AeNetArchitectureFromJson(ToJson(a));
  EXPECT_EQ(ToJson(b), ToJson(a));
  EXPECT_EQ(b.type, "resnet");
  EXPECT_EQ(AeNetArchitecture::Preset("resnet_s").type, "resnet");
  AeNetArchitecture bad = a;
  bad.block_dims = {8, 12, 16};
  EXPECT_THROW(bad.Check(), gigapose::Error);
  bad = a;
  bad.type = "transformer";
  EXPECT_THROW(bad.Check(), gigapose::Error);
  nlohmann::json j = ToJson(a);
  j["depth"] = 3;  // a ViT field in a resnet description
  EXPECT_THROW(AeNetArchitectureFromJson(j), gigapose::Error);
}

TEST(ResNetAe, WeightFileRoundTripThroughGigaPoseNetworks) {
  NetworkArchitecture arch;
  arch.ae = SmallResNet();
  arch.ist.initial_dim = 8, arch.ist.block_dims = {8, 8, 16, 16}, arch.ist.descriptor_size = 8;
  arch.ist.hidden_dim = 8;
  const auto nets = GigaPoseNetworks::CreateRandom(arch, NetworkOptions{}, 4);
  const std::string path = testing::CreateTestDir() + "/resnet.gpw";
  nets->Save(path, nlohmann::json{{"source", "test"}});
  const auto loaded = GigaPoseNetworks::Load(path, NetworkOptions{});
  const std::vector<float> image(3 * 224 * 224, 0.25f);
  EXPECT_EQ(nets->AeFeatures(image.data(), 1).data, loaded->AeFeatures(image.data(), 1).data);
  EXPECT_EQ(loaded->ae_dim(), 24);
  EXPECT_NE(loaded->Description().find("F_ae ResNet"), std::string::npos) << loaded->Description();
}

// The features on a coarser grid (PoseEstimatorOptions::angle_search): the input resized to 16 x grid pixels,
// grid x grid unit-norm cells; grid 16 is exactly AeFeatures (input_size 256); a ViT F_ae refuses.
TEST(ResNetAe, FeaturesOnACoarserGridResizeTheInput) {
  torch::manual_seed(0);
  auto net = MakeAeNetwork(SmallResNet());
  net->InitRandom();
  net->eval();
  const torch::Tensor images = torch::randn({2, 3, 224, 224});
  const torch::Tensor coarse = net->AeFeaturesOnGrid(images, 12);
  ASSERT_EQ(coarse.sizes(), (std::vector<int64_t>{2, 24, 12, 12}));
  EXPECT_TRUE(torch::allclose(coarse.norm(2, 1), torch::ones({2, 12, 12}), 1e-5, 1e-5));
  EXPECT_TRUE(torch::equal(net->AeFeaturesOnGrid(images, 16), net->AeFeatures(images)));
  // The same as the full network on the input resized to 192 px first (bilinear, align_corners as the backbone).
  namespace F = torch::nn::functional;
  const torch::Tensor resized = F::interpolate(
      images, F::InterpolateFuncOptions().size(std::vector<int64_t>{192, 192}).mode(torch::kBilinear).align_corners(true));
  EXPECT_TRUE(torch::allclose(coarse, net->AeFeaturesOnGrid(resized, 12), 1e-5, 1e-5));
  AeNetArchitecture vit = AeNetArchitecture::Preset("vit_tiny");
  auto transformer = MakeAeNetwork(vit);
  EXPECT_THROW(transformer->AeFeaturesOnGrid(images, 12), gigapose::Error);
}

}  // namespace
}  // namespace gigapose
