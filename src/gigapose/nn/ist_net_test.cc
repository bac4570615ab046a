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

// Runs on the in-repository subset (testdata/reference/ist_net_subset.pt: every weight and pair output, the
// backbone input of image 0 only) and, when ../shared holds it, on the full official fixture (both images, every
// backbone intermediate). Every size and count comes from the fixture.
class IstNetFixture : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    const std::string path = testing::FixturePath(GetParam(), "reference/ist_net_subset.pt", kSharedFixture);
    if (path.empty()) GTEST_SKIP() << testing::MissingSharedMessage(kSharedFixture);
    f_ = LoadTensorDict(path);
    arch_ = FixtureArchitecture(f_);
    net_ = IstNet(arch_);
    std::set<std::string> consumed;
    const auto state = testing::StateTensors(f_, "");
    LoadModuleTensors(*net_, state, "", "ist_net.pt", &consumed);
    EXPECT_EQ(consumed.size(), state.size()) << "every state.* tensor of the fixture is a module tensor";
    EXPECT_EQ(state.size(), ExpectedTensors(arch_).size()) << "the fixture holds every tensor of its architecture";
    net_->eval();
  }
  // The feature maps of the pairs' template (src) or query (tar) images, from the fixture's `features`.
  torch::Tensor PairFeatures(const std::string& index_key) {
    return f_.at("features").index_select(0, f_.at(index_key).to(torch::kLong));
  }
  // The number of valid pairs: both points inside the grid (-1 marks an empty slot).
  int64_t NumValidPairs() {
    const torch::Tensor valid = (f_.at("pairs.src_pts") >= 0).all(-1).logical_and((f_.at("pairs.tar_pts") >= 0).all(-1));
    return valid.sum().item<int64_t>();
  }
  static constexpr const char* kSharedFixture = "fixtures/reference/ist_net.pt";
  std::map<std::string, torch::Tensor> f_;
  IstNetArchitecture arch_;
  IstNet net_{nullptr};
};

TEST_P(IstNetFixture, BackboneMatchesOfficialResNet) {
  torch::NoGradGuard no_grad;
  const torch::Tensor input = f_.at("input");
  const int64_t n = input.size(0);
  ASSERT_GE(f_.at("features").size(0), n) << "features[i] is the backbone output of input[i]";
  const IstBackboneOutputs out = net_->backbone->Forward(input, /*intermediates=*/true);
  EXPECT_LE(MaxAbsDiff(out.features, f_.at("features").slice(0, 0, n)), kTolerance);
  // The intermediates the fixture holds (all four in the official file, layer4_out in the subset).
  const std::vector<std::pair<std::string, torch::Tensor>> stages = {{"backbone.input_resized", out.input_resized},
                                                                     {"backbone.layer2_out", out.layer2_out},
                                                                     {"backbone.layer3_out", out.layer3_out},
                                                                     {"backbone.layer4_out", out.layer4_out}};
  int checked = 0;
  for (const auto& [key, ours] : stages) {
    if (!f_.count(key)) continue;
    EXPECT_LE(MaxAbsDiff(ours, f_.at(key)), kTolerance) << key;
    ++checked;
  }
  EXPECT_GE(checked, 1) << "the fixture holds no backbone intermediate";
}

// The training path (ISTNet.forward). End to end from the images when the fixture holds every image the pairs
// name (the official file); the subset holds image 0 only, so there it runs from the fixture's feature maps
// through the calls Forward makes after the backbone (GatherPairs, then the regressor with normalisation); the
// backbone itself is BackboneMatchesOfficialResNet's.
TEST_P(IstNetFixture, ForwardPathMatchesOfficial) {
  torch::NoGradGuard no_grad;
  const torch::Tensor src_idx = f_.at("pairs.src_img_index"), tar_idx = f_.at("pairs.tar_img_index");
  const int64_t num_images = f_.at("input").size(0);
  const bool has_images = src_idx.max().item<int64_t>() < num_images && tar_idx.max().item<int64_t>() < num_images;
  IstForwardOutput out;
  if (has_images) {
    SCOPED_TRACE("from the images");
    out = net_->Forward(f_.at("input").index_select(0, src_idx), f_.at("input").index_select(0, tar_idx),
                        f_.at("pairs.src_pts"), f_.at("pairs.tar_pts"));
  } else {
    SCOPED_TRACE("from the fixture's feature maps");
    torch::Tensor valid;
    out.regressor_input = net_->GatherPairs(PairFeatures("pairs.src_img_index"), PairFeatures("pairs.tar_img_index"),
                                            f_.at("pairs.src_pts"), f_.at("pairs.tar_pts"), &valid);
    const RegressorOutput r = net_->regressor->forward(out.regressor_input, arch_.normalize_output);
    out.scale = r.scale;
    out.cos_sin = r.cos_sin;
  }
  const int64_t num_valid = NumValidPairs();
  ASSERT_EQ(out.regressor_input.size(0), num_valid);
  ASSERT_EQ(f_.at("forward.scale").size(0), num_valid);
  EXPECT_LE(MaxAbsDiff(out.regressor_input, f_.at("pairs.regressor_input")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.scale, f_.at("forward.scale")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.cos_sin, f_.at("forward.inplane")), kTolerance);
  if (arch_.normalize_output) {
    EXPECT_LE(MaxAbsDiff(out.cos_sin.norm(2, 1), torch::ones({num_valid})), 1e-5) << "forward path is L2-normalised";
  }
}

// The test path (ISTNet.inference) on the fixture's feature maps (their parity with the backbone is the test above).
TEST_P(IstNetFixture, InferencePathMatchesOfficial) {
  torch::NoGradGuard no_grad;
  const IstInferenceOutput out = net_->Inference(PairFeatures("pairs.src_img_index"),
                                                 PairFeatures("pairs.tar_img_index"), f_.at("pairs.src_pts"),
                                                 f_.at("pairs.tar_pts"));
  EXPECT_LE(MaxAbsDiff(out.scale, f_.at("inference.scale")), kTolerance);
  EXPECT_LE(MaxAbsDiff(out.cos_sin, f_.at("inference.cos_sin")), kTolerance);
  // Empty slots hold exactly -1000, and the raw (cos, sin) are not unit vectors.
  const torch::Tensor empty = (f_.at("pairs.src_pts") < 0).any(-1).logical_or((f_.at("pairs.tar_pts") < 0).any(-1));
  const int64_t num_empty = empty.sum().item<int64_t>();
  EXPECT_EQ(num_empty + NumValidPairs(), empty.numel());
  EXPECT_GT(num_empty, 0) << "the fixture has empty slots";
  EXPECT_TRUE((out.scale.index({empty}) == -1000).all().item<bool>());
  EXPECT_TRUE((f_.at("inference.scale").index({empty}) == -1000).all().item<bool>());
  const torch::Tensor norms = out.cos_sin.index({empty.logical_not()}).norm(2, 1);
  EXPECT_GT((norms - 1).abs().max().item<double>(), 1e-3);
}

TEST_P(IstNetFixture, RejectsPointsOutsideTheGrid) {
  torch::NoGradGuard no_grad;
  const int64_t grid = f_.at("features").size(-1);
  const torch::Tensor feat = torch::zeros({1, arch_.descriptor_size, grid, grid});
  const torch::Tensor ok = torch::tensor({{{3, 4}}}, torch::kLong);
  const torch::Tensor bad = torch::tensor({{{grid, int64_t{0}}}}, torch::kLong);
  EXPECT_NO_THROW(net_->Inference(feat, feat, ok, ok));
  EXPECT_THROW(net_->Inference(feat, feat, ok, bad), Error);
  EXPECT_THROW(net_->Inference(feat, feat, ok, torch::zeros({1, 1, 3}, torch::kLong)), Error);
  const torch::Tensor input = f_.at("input");
  EXPECT_THROW(net_->backbone->forward(torch::zeros({1, input.size(1) + 1, input.size(2), input.size(3)})), Error);
}

INSTANTIATE_TEST_SUITE_P(Fixtures, IstNetFixture, ::testing::ValuesIn(testing::FixtureSources()),
                         [](const auto& info) { return info.param; });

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
      ReadJsonFile(gigapose::testing::TestDataPath("reference/gigapose_checkpoint_keys.json"));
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
