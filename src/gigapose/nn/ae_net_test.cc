#include "gigapose/nn/ae_net.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "gigapose/nn/torch_test_util.h"
#include "gigapose/nn/weight_file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

using testing::LoadTensorDict;
using testing::MaxAbsDiff;

constexpr double kTolerance = 1e-4;  // fp32 parity with the official DINOv2 (issue: <= 1e-4 on every output)

AeNetArchitecture FixtureArchitecture(const std::map<std::string, torch::Tensor>& f) {
  AeNetArchitecture a;
  a.img_size = f.at("cfg.img_size").item<int64_t>();
  a.patch_size = f.at("cfg.patch_size").item<int64_t>();
  a.embed_dim = f.at("cfg.embed_dim").item<int64_t>();
  a.depth = f.at("cfg.depth").item<int64_t>();
  a.num_heads = f.at("cfg.num_heads").item<int64_t>();
  a.ffn_hidden = f.at("cfg.ffn_hidden").item<int64_t>();
  a.layerscale = f.at("cfg.init_values").item<double>() > 0;
  a.layernorm_eps = f.at("cfg.layernorm_eps").item<double>();
  a.interpolate_offset = f.at("cfg.interpolate_offset").item<double>();
  a.num_register_tokens = f.at("cfg.num_register_tokens").item<int64_t>();
  a.qkv_bias = f.at("cfg.qkv_bias").item<int64_t>() != 0;
  EXPECT_EQ(f.at("cfg.interpolate_antialias").item<int64_t>(), 0);
  EXPECT_EQ(f.at("cfg.mlp_ratio").item<double>() * a.embed_dim, a.ffn_hidden);
  return a;
}

// The official DINOv2 fixture (vit_small_config.pt) is 5 MB, 2.1 MB of it weights: too large for the repository
// (testdata/README.md), so these tests need ../shared. The architecture, batch and image size come from the file.
class AeNetFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    GIGAPOSE_SKIP_WITHOUT_SHARED(kFixture);
    fixture_ = LoadTensorDict(gigapose::testing::SharedPath(kFixture));
    arch_ = FixtureArchitecture(fixture_);
    net_ = DinoVisionTransformer(arch_);
    std::set<std::string> consumed;
    LoadModuleTensors(*net_, testing::StateTensors(fixture_, ""), "", "vit_small_config.pt", &consumed);
    size_t n_state = 0;
    for (const auto& item : fixture_) n_state += item.first.rfind("state.", 0) == 0;
    EXPECT_EQ(consumed.size(), n_state) << "every state.* tensor of the fixture is a module tensor";
    EXPECT_EQ(n_state, ExpectedTensors(arch_).size()) << "the fixture holds every tensor of its architecture";
    net_->eval();
    const torch::Tensor input = fixture_.at("input");
    batch_ = input.size(0);
    height_ = input.size(2);
    width_ = input.size(3);
  }
  static constexpr const char* kFixture = "fixtures/reference/vit_small_config.pt";
  std::map<std::string, torch::Tensor> fixture_;
  AeNetArchitecture arch_;
  DinoVisionTransformer net_{nullptr};
  int64_t batch_ = 0, height_ = 0, width_ = 0;
};

TEST_F(AeNetFixture, MatchesOfficialDinoV2OnEveryOutput) {
  torch::NoGradGuard no_grad;
  const torch::Tensor input = fixture_.at("input");
  const int64_t grid_h = height_ / arch_.patch_size, grid_w = width_ / arch_.patch_size;
  EXPECT_LE(MaxAbsDiff(net_->InterpolatePosEncoding(height_, width_), fixture_.at("pos_embed_interp")), kTolerance);
  EXPECT_LE(MaxAbsDiff(net_->PrepareTokens(input), fixture_.at("prepared_tokens")), kTolerance);
  const VitFeatures out = net_->ForwardFeatures(input, /*with_norm=*/true, /*with_blocks=*/true);
  ASSERT_EQ(static_cast<int>(out.block_outputs.size()), arch_.depth);
  for (int i = 0; i < arch_.depth; ++i) {
    EXPECT_LE(MaxAbsDiff(out.block_outputs[i], fixture_.at("block_outputs." + std::to_string(i))), kTolerance)
        << "block " << i;
  }
  EXPECT_FALSE(fixture_.count("block_outputs." + std::to_string(arch_.depth))) << "more blocks than cfg.depth";
  EXPECT_LE(MaxAbsDiff(out.x_prenorm, fixture_.at("x_prenorm")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.x_prenorm.slice(1, 1), fixture_.at("x_prenorm_patch")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.x_norm.slice(1, 1), fixture_.at("x_norm_patchtokens")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.x_norm.select(1, 0), fixture_.at("x_norm_clstoken")), kTolerance);
  const torch::Tensor features = net_->AeFeatures(input);
  EXPECT_EQ(features.sizes(), (std::vector<int64_t>{batch_, arch_.embed_dim, grid_h, grid_w}));
  EXPECT_LE(MaxAbsDiff(features, fixture_.at("ae_features")), kTolerance);
  // Unit norm per patch.
  EXPECT_LE(MaxAbsDiff(features.norm(2, 1), torch::ones({batch_, grid_h, grid_w})), 1e-5);
}

TEST_F(AeNetFixture, PositionalTableIsExactAndCachedPerSize) {
  torch::NoGradGuard no_grad;
  const torch::Tensor a = net_->InterpolatePosEncoding(height_, width_);
  // The fixture says LibTorch's scale-factor bicubic reproduces the table exactly.
  EXPECT_EQ(MaxAbsDiff(a, fixture_.at("pos_embed_interp")), 0.0);
  const torch::Tensor b = net_->InterpolatePosEncoding(height_, width_);
  EXPECT_EQ(a.data_ptr(), b.data_ptr()) << "the second call must return the cached table";
  const int64_t half = height_ / 2 / arch_.patch_size * arch_.patch_size;  // another multiple of the patch size
  const torch::Tensor c = net_->InterpolatePosEncoding(half, half);
  EXPECT_EQ(c.size(1), 1 + (half / arch_.patch_size) * (half / arch_.patch_size));
  // At the pre-training size the table is returned unchanged.
  EXPECT_EQ(net_->InterpolatePosEncoding(arch_.img_size, arch_.img_size).data_ptr(), net_->pos_embed.data_ptr());
  net_->ClearCache();
  EXPECT_NE(net_->InterpolatePosEncoding(height_, width_).data_ptr(), a.data_ptr());
}

TEST_F(AeNetFixture, RejectsBadInputShapes) {
  torch::NoGradGuard no_grad;
  EXPECT_THROW(net_->AeFeatures(torch::zeros({1, 4, height_, width_})), Error);
  EXPECT_THROW(net_->AeFeatures(torch::zeros({1, 3, height_ + 1, width_})), Error);
  EXPECT_THROW(net_->AeFeatures(torch::zeros({3, height_, width_})), Error);
}

void ExpectModuleMatchesSpecs(torch::nn::Module& module, const std::vector<TensorSpec>& specs) {
  std::map<std::string, std::vector<int64_t>> actual;
  for (const auto& item : module.named_parameters(true)) actual[item.key()] = item.value().sizes().vec();
  for (const auto& item : module.named_buffers(true)) actual[item.key()] = item.value().sizes().vec();
  ASSERT_EQ(actual.size(), specs.size());
  for (const TensorSpec& spec : specs) {
    ASSERT_TRUE(actual.count(spec.name)) << spec.name;
    EXPECT_EQ(actual.at(spec.name), spec.shape) << spec.name;
  }
}

TEST(AeNetArchitecture, ExpectedTensorsMatchTheModule) {
  for (const std::string preset : {"vit_tiny", "vit_s"}) {
    SCOPED_TRACE(preset);
    const AeNetArchitecture a = AeNetArchitecture::Preset(preset);
    DinoVisionTransformer net(a);
    ExpectModuleMatchesSpecs(*net, ExpectedTensors(a));
  }
  AeNetArchitecture swiglu = AeNetArchitecture::Preset("vit_tiny");
  swiglu.ffn_layer = "swiglu";
  swiglu.ffn_hidden = 256;
  swiglu.layerscale = false;
  swiglu.qkv_bias = false;
  DinoVisionTransformer net(swiglu);
  ExpectModuleMatchesSpecs(*net, ExpectedTensors(swiglu));
  torch::NoGradGuard no_grad;
  net->InitRandom();
  net->eval();
  EXPECT_EQ(net->AeFeatures(torch::randn({1, 3, 224, 224})).sizes(),
            (std::vector<int64_t>{1, swiglu.embed_dim, 224 / swiglu.patch_size, 224 / swiglu.patch_size}));
}

TEST(AeNetArchitecture, PresetsAndFlops) {
  const AeNetArchitecture l = AeNetArchitecture::Preset("vit_l");
  EXPECT_EQ(l.embed_dim, 1024);
  EXPECT_EQ(l.pos_grid(), 37);
  // The official checkpoint listing counts the float elements of ViT-L/14 + the official ISTNet.
  const nlohmann::json keys =
      ReadJsonFile(gigapose::testing::TestDataPath("reference/gigapose_checkpoint_keys.json"));
  EXPECT_EQ(NumParameters(l) + NumParameters(IstNetArchitecture{}), keys.at("num_float_elements").get<int64_t>());
  // Every ae_net.dinov2_model.* key of the official listing, in order, with its shape and dtype.
  const std::vector<TensorSpec> specs = ExpectedTensors(l);
  std::vector<TensorSpec> listed;
  for (const auto& k : keys.at("keys")) {
    const std::string name = k.at("name");
    const std::string prefix = "ae_net.dinov2_model.";
    if (name.rfind(prefix, 0) == 0) {
      listed.push_back({name.substr(prefix.size()), k.at("shape").get<std::vector<int64_t>>(), k.at("dtype")});
    }
  }
  ASSERT_EQ(listed.size(), specs.size());
  for (size_t i = 0; i < specs.size(); ++i) {
    EXPECT_EQ(listed[i].name, specs[i].name);
    EXPECT_EQ(listed[i].shape, specs[i].shape) << specs[i].name;
    EXPECT_EQ(listed[i].dtype, specs[i].dtype) << specs[i].name;
  }
  // Per block at 257 tokens: qkv 2*257*1024*3072 + attention 4*257^2*1024 + proj 2*257*1024^2
  // + MLP 4*257*1024*4096 = 6.739 GFLOP; x24 + patch embedding 2*256*1024*588 = 162.0 GFLOP.
  EXPECT_NEAR(ForwardFlops(l) / 1e9, 162.0, 0.1);
  EXPECT_THROW(AeNetArchitecture::Preset("vit_x"), Error);
}

}  // namespace
}  // namespace gigapose
