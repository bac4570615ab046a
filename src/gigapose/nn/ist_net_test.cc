#include "gigapose/nn/ist_net.h"

#include <gtest/gtest.h>

#include "gigapose/nn/torch_test_util.h"
#include "gigapose/nn/weight_file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

using testing::LoadTensorDict;
using testing::MaxAbsDiff;

constexpr double kTolerance = 1e-4;  // fp32 parity with the official ISTNet

IstNetArchitecture FixtureArchitecture(const std::map<std::string, torch::Tensor>& f) {
  IstNetArchitecture a;
  a.input_dim = f.at("cfg.input_dim").item<int64_t>();
  a.input_size = f.at("cfg.input_size").item<int64_t>();
  a.initial_dim = f.at("cfg.initial_dim").item<int64_t>();
  const torch::Tensor dims = f.at("cfg.block_dims");
  a.block_dims.clear();
  for (int64_t i = 0; i < dims.numel(); ++i) a.block_dims.push_back(dims[i].item<int64_t>());
  a.descriptor_size = f.at("cfg.descriptor_size").item<int64_t>();
  a.hidden_dim = f.at("cfg.hidden_dim").item<int64_t>();
  a.use_tanh_act = f.at("cfg.use_tanh_act").item<int64_t>() != 0;
  a.normalize_output = f.at("cfg.normalize_output").item<int64_t>() != 0;
  a.bn_eps = f.at("cfg.bn_eps").item<double>();
  EXPECT_EQ(f.at("cfg.n_heads").item<int64_t>(), 0);
  return a;
}

class IstNetFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    f_ = LoadTensorDict(gigapose::testing::SharedDir() + "/fixtures/reference/ist_net.pt");
    arch_ = FixtureArchitecture(f_);
    net_ = IstNet(arch_);
    std::set<std::string> consumed;
    const auto state = testing::StateTensors(f_, "");
    LoadModuleTensors(*net_, state, "", "ist_net.pt", &consumed);
    EXPECT_EQ(consumed.size(), state.size()) << "every state.* tensor of the fixture is a module tensor";
    EXPECT_EQ(state.size(), 133u);
    net_->eval();
  }
  torch::Tensor Images(const std::string& index_key) {
    return f_.at("input").index_select(0, f_.at(index_key).to(torch::kLong));
  }
  std::map<std::string, torch::Tensor> f_;
  IstNetArchitecture arch_;
  IstNet net_{nullptr};
};

TEST_F(IstNetFixture, BackboneMatchesOfficialResNet) {
  torch::NoGradGuard no_grad;
  const IstBackboneOutputs out = net_->backbone->Forward(f_.at("input"), /*intermediates=*/true);
  EXPECT_LE(MaxAbsDiff(out.input_resized, f_.at("backbone.input_resized")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.layer2_out, f_.at("backbone.layer2_out")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.layer3_out, f_.at("backbone.layer3_out")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.layer4_out, f_.at("backbone.layer4_out")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.features, f_.at("features")), kTolerance);
}

TEST_F(IstNetFixture, ForwardPathMatchesOfficial) {
  torch::NoGradGuard no_grad;
  const IstForwardOutput out = net_->Forward(Images("pairs.src_img_index"), Images("pairs.tar_img_index"),
                                             f_.at("pairs.src_pts"), f_.at("pairs.tar_pts"));
  ASSERT_EQ(out.regressor_input.size(0), 20);
  EXPECT_LE(MaxAbsDiff(out.regressor_input, f_.at("pairs.regressor_input")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.scale, f_.at("forward.scale")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.cos_sin, f_.at("forward.inplane")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.cos_sin.norm(2, 1), torch::ones({20})), 1e-5) << "forward path is L2-normalised";
}

TEST_F(IstNetFixture, InferencePathMatchesOfficial) {
  torch::NoGradGuard no_grad;
  const torch::Tensor src_feat = net_->backbone->forward(Images("pairs.src_img_index"));
  const torch::Tensor tar_feat = net_->backbone->forward(Images("pairs.tar_img_index"));
  const IstInferenceOutput out = net_->Inference(src_feat, tar_feat, f_.at("pairs.src_pts"), f_.at("pairs.tar_pts"));
  EXPECT_LE(MaxAbsDiff(out.scale, f_.at("inference.scale")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.cos_sin, f_.at("inference.cos_sin")), kTolerance);
  // Empty slots hold exactly -1000, and the raw (cos, sin) are not unit vectors.
  const torch::Tensor empty = f_.at("pairs.src_pts").select(-1, 0) < 0;
  EXPECT_EQ(empty.sum().item<int64_t>(), 4);
  EXPECT_TRUE((out.scale.index({empty}) == -1000).all().item<bool>());
  const torch::Tensor norms = out.cos_sin.index({empty.logical_not()}).norm(2, 1);
  EXPECT_GT((norms - 1).abs().max().item<double>(), 1e-3);
}

TEST_F(IstNetFixture, RejectsPointsOutsideTheGrid) {
  torch::NoGradGuard no_grad;
  const torch::Tensor feat = torch::zeros({1, arch_.descriptor_size, 16, 16});
  const torch::Tensor ok = torch::tensor({{{3, 4}}}, torch::kLong);
  const torch::Tensor bad = torch::tensor({{{16, 0}}}, torch::kLong);
  EXPECT_NO_THROW(net_->Inference(feat, feat, ok, ok));
  EXPECT_THROW(net_->Inference(feat, feat, ok, bad), Error);
  EXPECT_THROW(net_->Inference(feat, feat, ok, torch::zeros({1, 1, 3}, torch::kLong)), Error);
  EXPECT_THROW(net_->backbone->forward(torch::zeros({1, 1, 224, 224})), Error);
}

TEST(IstNetArchitecture, ExpectedTensorsMatchTheModuleAndOfficialListing) {
  const IstNetArchitecture official;  // configs/model/ist_net/resnet.yaml
  IstNet net(official);
  std::map<std::string, std::vector<int64_t>> actual;
  for (const auto& item : net->named_parameters(true)) actual[item.key()] = item.value().sizes().vec();
  for (const auto& item : net->named_buffers(true)) actual[item.key()] = item.value().sizes().vec();
  const std::vector<TensorSpec> specs = ExpectedTensors(official);
  ASSERT_EQ(actual.size(), specs.size());
  for (const TensorSpec& spec : specs) {
    ASSERT_TRUE(actual.count(spec.name)) << spec.name;
    EXPECT_EQ(actual.at(spec.name), spec.shape) << spec.name;
  }
  // The official checkpoint listing's ist_net.* keys, in order.
  const nlohmann::json keys =
      ReadJsonFile(gigapose::testing::SharedDir() + "/fixtures/reference/gigapose_checkpoint_keys.json");
  std::vector<TensorSpec> listed;
  for (const auto& k : keys.at("keys")) {
    const std::string name = k.at("name");
    if (name.rfind("ist_net.", 0) == 0) {
      listed.push_back({name.substr(8), k.at("shape").get<std::vector<int64_t>>(), k.at("dtype")});
    }
  }
  ASSERT_EQ(listed.size(), specs.size());
  for (size_t i = 0; i < specs.size(); ++i) {
    EXPECT_EQ(listed[i].name, specs[i].name);
    EXPECT_EQ(listed[i].shape, specs[i].shape) << specs[i].name;
    EXPECT_EQ(listed[i].dtype, specs[i].dtype) << specs[i].name;
  }
  // 13.4 M parameters (reference README).
  EXPECT_NEAR(NumParameters(official) / 1e6, 13.4, 0.05);
}

}  // namespace
}  // namespace gigapose
