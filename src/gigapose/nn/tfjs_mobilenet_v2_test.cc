#include "gigapose/nn/tfjs_mobilenet_v2.h"

#include <cstdlib>
#include <functional>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "gigapose/nn/mobilenet_v2.h"
#include "gigapose/nn/preprocess.h"
#include "gigapose/nn/torch_test_util.h"
#include "gigapose/nn/weight_file.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

using nlohmann::json;

// Parity tolerance with TFJS's outputs (pure-JS CPU kernels, float32): absolute, on values up to ~30.
constexpr double kTolerance = 1e-3;

torch::Tensor ReadF32(const std::string& path, const std::vector<int64_t>& shape) {
  const std::vector<char> bytes = ReadBinaryFile(path);
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  GP_CHECK(static_cast<int64_t>(bytes.size()) == 4 * n) << path << ": " << bytes.size() << " bytes for " << n;
  return torch::from_blob(const_cast<char*>(bytes.data()), shape, torch::kFloat32).clone();
}

// The block id of a fixture layer name ("expanded_conv_project_BN" -> 0, "block_12_add" -> 12).
int BlockOf(const std::string& layer) {
  if (layer.rfind("expanded_conv_", 0) == 0) return 0;
  GP_CHECK(layer.rfind("block_", 0) == 0) << layer;
  return std::stoi(layer.substr(6));
}

// Loads `model` into a trunk of `arch` and compares its outputs with every case of `cases_dir`/cases.json.
void ExpectParity(const TfjsLayersModel& model, const AeNetArchitecture& arch, const std::string& cases_dir) {
  MobileNetV2Trunk trunk(arch.width_multiplier, arch.cut_block, arch.bn_eps);
  std::map<std::string, torch::Tensor> tensors = ConvertKerasMobileNetV2(model, arch);
  std::set<std::string> consumed;
  LoadModuleTensors(*trunk, tensors, "trunk.", model.path, &consumed);
  EXPECT_EQ(consumed.size(), tensors.size()) << "every converted tensor is a trunk tensor";
  trunk->eval();
  const json cases = ReadJsonFile(JoinPaths(cases_dir, "cases.json"));
  const torch::Tensor input_nhwc = ReadF32(JoinPaths(cases_dir, cases["input"]["file"]),
                                           cases["input"]["shape"].get<std::vector<int64_t>>());
  const torch::Tensor input = input_nhwc.permute({0, 3, 1, 2}).contiguous();
  ASSERT_FALSE(cases["outputs"].empty());
  torch::NoGradGuard no_grad;
  for (const json& out : cases["outputs"]) {
    const std::string layer = out["layer"];
    const torch::Tensor expected =
        ReadF32(JoinPaths(cases_dir, out["file"]), out["shape"].get<std::vector<int64_t>>()).permute({0, 3, 1, 2});
    const torch::Tensor got = trunk->forward(input, BlockOf(layer));
    ASSERT_EQ(got.sizes(), expected.sizes()) << layer;
    const double diff = testing::MaxAbsDiff(got, expected);
    const double scale = expected.abs().max().item<double>();
    EXPECT_LE(diff, kTolerance) << layer << " (max |value| " << scale << ")";
    EXPECT_GT(scale, 0.1) << layer << ": the fixture output should not be near zero";
  }
}

std::string TinyDir() { return JoinPaths(testing::SourceDir(), "testdata/tfjs_mobilenet_v2_tiny"); }

AeNetArchitecture TinyArchitecture() {
  AeNetArchitecture a = AeNetArchitecture::MobileNetV2(16, 16);
  a.width_multiplier = 0.35;
  return a;
}

TEST(TfjsMobileNetV2, TinyRandomModelMatchesTfjsAtEveryBlockOutput) {
  const TfjsLayersModel model = ReadTfjsLayersModel(TinyDir());
  EXPECT_EQ(model.weights.count("Conv1/kernel"), 1u);
  ExpectParity(model, TinyArchitecture(), TinyDir());
}

// The fetched nsfwjs model (scripts/fetch_pretrained.sh) against TFJS's outputs stored in the repository.
TEST(TfjsMobileNetV2, NsfwjsImageNetModelMatchesTfjs) {
  const char* cache = std::getenv("GIGAPOSE_CACHE");
  const char* home = std::getenv("HOME");
  const std::string root = cache ? cache : std::string(home ? home : "") + "/.cache/gigapose";
  const std::string dir = JoinPaths(root, "pretrained/nsfwjs-4.4.0/mobilenet_v2");
  if (!FileExists(JoinPaths(dir, "model.json"))) {
    GTEST_SKIP() << "needs the nsfwjs@4.4.0 MobileNetV2 in " << dir << " (bash scripts/fetch_pretrained.sh)";
  }
  ExpectParity(ReadTfjsLayersModel(dir), AeNetArchitecture::MobileNetV2(128, 13),
               JoinPaths(testing::SourceDir(), "testdata/nsfwjs_mobilenet_v2_outputs"));
}

// A copy of the tiny model whose model.json was changed by `edit`.
std::string EditedCopy(const std::function<void(json&)>& edit) {
  const std::string dir = testing::CreateTestDir();
  json j = ReadJsonFile(JoinPaths(TinyDir(), "model.json"));
  edit(j);
  WriteJsonFile(JoinPaths(dir, "model.json"), j, -1);
  const std::vector<char> bin = ReadBinaryFile(JoinPaths(TinyDir(), "group1.bin"));
  WriteBinaryFile(JoinPaths(dir, "group1.bin"), bin.data(), bin.size());
  return dir;
}

json& Layer(json& model, const std::string& name) {
  for (json& layer : model["modelTopology"]["config"]["layers"]) {
    if (layer["name"] == name) return layer;
  }
  GP_THROW() << "no layer " << name;
}

void ExpectConvertError(const std::string& dir, const AeNetArchitecture& arch, const std::string& needle) {
  try {
    ConvertKerasMobileNetV2(ReadTfjsLayersModel(dir), arch);
    ADD_FAILURE() << "no error; expected one mentioning '" << needle << "'";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(TfjsMobileNetV2, RejectsTopologiesTheTrunkDoesNotImplement) {
  // Another width multiplier than the architecture's: the kernel shape names the tensor.
  ExpectConvertError(TinyDir(), AeNetArchitecture::MobileNetV2(16, 16), "kernel of 'Conv1'");
  // Symmetric padding before a stride-2 convolution.
  ExpectConvertError(EditedCopy([](json& j) { Layer(j, "block_3_pad")["config"]["padding"] = {{1, 1}, {1, 1}}; }),
                     TinyArchitecture(), "block_3_pad");
  // A plain ReLU instead of ReLU6.
  ExpectConvertError(EditedCopy([](json& j) { Layer(j, "block_2_expand_relu")["config"].erase("max_value"); }),
                     TinyArchitecture(), "block_2_expand_relu");
  // Another BatchNorm epsilon.
  ExpectConvertError(EditedCopy([](json& j) { Layer(j, "bn_Conv1")["config"]["epsilon"] = 1e-5; }),
                     TinyArchitecture(), "epsilon");
}

TEST(TfjsMobileNetV2, ReaderErrorsNameTheFile) {
  EXPECT_THROW(ReadTfjsLayersModel("/nonexistent/model.json"), Error);
  // A weight file one byte short.
  const std::string dir = EditedCopy([](json&) {});
  std::vector<char> bin = ReadBinaryFile(JoinPaths(dir, "group1.bin"));
  bin.pop_back();
  WriteBinaryFile(JoinPaths(dir, "group1.bin"), bin.data(), bin.size());
  try {
    ReadTfjsLayersModel(dir);
    ADD_FAILURE() << "a truncated weight file was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(dir), std::string::npos) << e.what();
  }
  // An unsupported stored dtype.
  const std::string dir2 = EditedCopy([](json& j) { j["weightsManifest"][0]["weights"][0]["quantization"]["dtype"] = "int4"; });
  EXPECT_THROW(ReadTfjsLayersModel(dir2), Error);
}

TEST(MobileNetV2Ae, ExpectedTensorsShapesAndOrthogonalProjection) {
  torch::manual_seed(0);
  const AeNetArchitecture arch = AeNetArchitecture::MobileNetV2(128, 12);
  EXPECT_EQ(arch.input_size, 256);
  MobileNetV2AeImpl net(arch);
  net.InitRandom();
  net.train();  // BatchNorm stays in eval mode: the output does not depend on the batch
  std::map<std::string, std::vector<int64_t>> have;
  for (const auto& p : net.named_parameters()) have[p.key()] = p.value().sizes().vec();
  for (const auto& b : net.named_buffers()) have[b.key()] = b.value().sizes().vec();
  const std::vector<TensorSpec> expected = ExpectedTensors(arch);
  ASSERT_EQ(have.size(), expected.size());
  for (const TensorSpec& spec : expected) {
    ASSERT_TRUE(have.count(spec.name)) << spec.name;
    EXPECT_EQ(have[spec.name], spec.shape) << spec.name;
  }
  const torch::Tensor images = torch::randn({2, 3, 224, 224});
  const torch::Tensor f = net.AeFeatures(images);
  ASSERT_EQ(f.sizes(), (std::vector<int64_t>{2, 128, 16, 16}));
  EXPECT_TRUE(torch::allclose(f.norm(2, 1), torch::ones({2, 16, 16}), 1e-5, 1e-5));
  const torch::Tensor single = net.AeFeatures(images.slice(0, 0, 1));
  EXPECT_LT(testing::MaxAbsDiff(single, f.slice(0, 0, 1)), 1e-5) << "BatchNorm must use running statistics";
  // 128 >= 96 trunk channels: the orthogonal projection keeps the trunk's patch cosines (bias 0).
  torch::NoGradGuard no_grad;
  const ClipNormalization clip;
  const torch::Tensor mean = torch::tensor({clip.mean[0], clip.mean[1], clip.mean[2]}).view({1, 3, 1, 1});
  const torch::Tensor std = torch::tensor({clip.std[0], clip.std[1], clip.std[2]}).view({1, 3, 1, 1});
  const torch::Tensor x = torch::nn::functional::interpolate(
      (images * std + mean) * 2 - 1,
      torch::nn::functional::InterpolateFuncOptions().size(std::vector<int64_t>{256, 256}).mode(torch::kBilinear).align_corners(true));
  const torch::Tensor raw = torch::nn::functional::normalize(net.trunk()->forward(x),
                                                             torch::nn::functional::NormalizeFuncOptions().dim(1));
  const torch::Tensor raw_cos = torch::einsum("cp,cq->pq", {raw[0].flatten(1), raw[1].flatten(1)});
  const torch::Tensor f_cos = torch::einsum("cp,cq->pq", {f[0].flatten(1), f[1].flatten(1)});
  EXPECT_LT(testing::MaxAbsDiff(raw_cos, f_cos), 1e-4);
  EXPECT_GT(ForwardFlops(arch), 0.3e9);
  EXPECT_LT(ForwardFlops(arch), 1.0e9);
}

TEST(MobileNetV2Ae, ArchitectureJsonRoundTripsAndRejectsBadValues) {
  const AeNetArchitecture a = AeNetArchitecture::MobileNetV2(96, 12);
  const AeNetArchitecture b = AeNetArchitectureFromJson(ToJson(a));
  EXPECT_EQ(ToJson(b), ToJson(a));
  EXPECT_EQ(AeNetArchitecture::Preset("mobilenet_v2").type, "mobilenet_v2");
  AeNetArchitecture bad = a;
  bad.input_size = 224;  // 224 / 16 = 14, not the 16 x 16 grid
  EXPECT_THROW(bad.Check(), Error);
  bad = a;
  bad.cut_block = 17;
  EXPECT_THROW(bad.Check(), Error);
  json j = ToJson(a);
  j["block_dims"] = {1, 2, 3, 4};
  EXPECT_THROW(AeNetArchitectureFromJson(j), Error);
  // Keras block widths of alpha 1.0: block 12 gives 96 channels at stride 16.
  const std::vector<MobileNetV2Block> blocks = MobileNetV2Blocks(1.0, 16);
  EXPECT_EQ(blocks[12].out_channels, 96);
  EXPECT_EQ(blocks[16].out_channels, 320);
  EXPECT_EQ(blocks[12].expanded_channels, 576);
  EXPECT_TRUE(blocks[12].residual);
  EXPECT_FALSE(blocks[13].residual);
  EXPECT_EQ(MobileNetV2StemChannels(1.0), 32);
}

}  // namespace
}  // namespace gigapose
