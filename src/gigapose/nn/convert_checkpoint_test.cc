// Tests python/convert_checkpoint.py (run with Debian's /usr/bin/python3 + python3-torch) against the C++
// weight reader: the official key listing (dry run, ViT-L + ISTNet, no tensor data) and a scaled-down
// synthetic Lightning checkpoint built by python/make_synthetic_checkpoint.py. Also
// scripts/set_weight_recommendations.py, which writes the recommendations GigaPoseNetworks::Load reads.

#include <gtest/gtest.h>

#include <cstdlib>

#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/nn/torch_test_util.h"
#include "gigapose/nn/weight_file.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

const char* kPython = "/usr/bin/python3";

std::string Script(const std::string& name) { return gigapose::testing::SourceDir() + "/python/" + name; }
std::string KeysJson() {
  return gigapose::testing::TestDataPath("reference/gigapose_checkpoint_keys.json");
}

int RunCommand(const std::string& command, const std::string& log) {
  const int rc = std::system((command + " > '" + log + "' 2>&1").c_str());
  if (rc != 0) std::printf("command failed (%d): %s\n%s\n", rc, command.c_str(), ReadTextFile(log).c_str());
  return rc;
}

std::string MappedName(const std::string& key) {
  for (const auto& [from, to] : std::vector<std::pair<std::string, std::string>>{
           {"ae_net.dinov2_model.", "ae."}, {"ist_net.backbone.", "ist.backbone."},
           {"ist_net.regressor.", "ist.regressor."}}) {
    if (key.rfind(from, 0) == 0) return to + key.substr(from.size());
  }
  return "";
}

TEST(ConvertCheckpoint, DryRunMapsEveryOfficialKeyWithItsShape) {
  const std::string dir = gigapose::testing::CreateTestDir();
  ASSERT_EQ(RunCommand(std::string(kPython) + " " + Script("convert_checkpoint.py") + " --dry-run-keys '" + KeysJson() +
                    "' --report " + dir + "/report.json",
                dir + "/log.txt"),
            0);
  const nlohmann::json report = ReadJsonFile(dir + "/report.json");
  const NetworkArchitecture arch = NetworkArchitectureFromJson(report.at("architecture"));
  // The official model: dinov2_vitl14 + resnet.yaml ISTNet.
  EXPECT_EQ(ToJson(arch.ae), ToJson(AeNetArchitecture::Preset("vit_l")));
  EXPECT_EQ(ToJson(arch.ist), ToJson(IstNetArchitecture{}));
  const nlohmann::json listing = ReadJsonFile(KeysJson());
  const size_t num_keys = listing.at("num_tensors").get<size_t>();
  ASSERT_EQ(listing.at("keys").size(), num_keys);
  std::map<std::string, nlohmann::json> by_source;
  for (const auto& t : report.at("tensors")) by_source[t.at("source")] = t;
  ASSERT_EQ(by_source.size(), num_keys) << "every official key is mapped exactly once";
  std::set<std::string> mapped;
  for (const auto& k : listing.at("keys")) {
    const std::string key = k.at("name");
    ASSERT_TRUE(by_source.count(key)) << "official key not mapped: " << key;
    const nlohmann::json& t = by_source.at(key);
    EXPECT_EQ(t.at("name"), MappedName(key));
    EXPECT_EQ(t.at("shape"), k.at("shape")) << key;
    EXPECT_EQ(t.at("dtype"), k.at("dtype")) << key;
    mapped.insert(t.at("name").get<std::string>());
  }
  // The C++ side expects exactly these names and shapes for that architecture: nothing left over.
  const std::vector<TensorSpec> expected = ExpectedTensors(arch);
  ASSERT_EQ(expected.size(), num_keys);
  for (const TensorSpec& spec : expected) {
    ASSERT_TRUE(mapped.count(spec.name)) << spec.name;
  }
  size_t i = 0;
  for (const auto& t : report.at("tensors")) {
    EXPECT_EQ(t.at("name"), expected[i].name);
    EXPECT_EQ(t.at("shape").get<std::vector<int64_t>>(), expected[i].shape) << expected[i].name;
    EXPECT_EQ(t.at("dtype"), expected[i].dtype) << expected[i].name;
    ++i;
  }
}

class SyntheticCheckpoint : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = gigapose::testing::CreateTestDir();
    ASSERT_EQ(RunCommand(std::string(kPython) + " " + Script("make_synthetic_checkpoint.py") + " --keys '" + KeysJson() +
                      "' --scale-down --seed 5 --out " + dir_ + "/synth.ckpt --expected " + dir_ + "/expected.pt",
                  dir_ + "/make.txt"),
              0);
    expected_ = testing::LoadTensorDict(dir_ + "/expected.pt");
  }
  int Convert(const std::string& ckpt, const std::string& out) {
    return RunCommand(std::string(kPython) + " " + Script("convert_checkpoint.py") + " " + ckpt + " " + out,
               dir_ + "/convert.txt");
  }
  std::string dir_;
  std::map<std::string, torch::Tensor> expected_;
};

TEST_F(SyntheticCheckpoint, ConvertedFileLoadsWithEveryTensorConsumed) {
  ASSERT_EQ(Convert(dir_ + "/synth.ckpt", dir_ + "/synth.gpw"), 0);
  const WeightFile w = ReadWeightFile(dir_ + "/synth.gpw");
  EXPECT_EQ(w.architecture.ae.embed_dim, 64);
  EXPECT_EQ(w.architecture.ae.depth, 2);
  EXPECT_EQ(w.architecture.ae.num_heads, 1);
  EXPECT_EQ(w.architecture.ae.ffn_hidden, 256);
  EXPECT_EQ(w.architecture.ae.img_size, 518);
  EXPECT_EQ(w.architecture.ist.block_dims, (std::vector<int>{16, 24, 32, 64}));
  EXPECT_EQ(w.architecture.ist.descriptor_size, 32);
  EXPECT_EQ(w.architecture.ist.hidden_dim, 32);
  EXPECT_EQ(w.provenance.at("source"), "synth.ckpt");
  // Every checkpoint tensor arrives under its mapped name with identical values; nothing else.
  ASSERT_EQ(w.tensors.size(), expected_.size());
  for (const auto& item : expected_) {
    const std::string name = MappedName(item.first);
    ASSERT_TRUE(w.tensors.count(name)) << item.first;
    EXPECT_TRUE(torch::equal(w.tensors.at(name), item.second)) << item.first;
  }
  // The facade loads it (the loader checks that every tensor is consumed by a module) and runs.
  const auto nets = GigaPoseNetworks::Load(dir_ + "/synth.gpw", NetworkOptions{});
  const std::vector<float> image(3 * 224 * 224, 0.1f);
  EXPECT_EQ(nets->AeFeatures(image.data(), 1).c, 64);
  EXPECT_EQ(nets->IstFeatures(image.data(), 1).c, 32);
}

TEST_F(SyntheticCheckpoint, ConverterRejectsUnknownMissingAndMisshapedKeys) {
  auto write_ckpt = [&](const std::string& path, const std::map<std::string, torch::Tensor>& state) {
    c10::Dict<std::string, at::Tensor> dict;
    for (const auto& item : state) dict.insert(item.first, item.second);
    c10::impl::GenericDict root(c10::StringType::get(), c10::AnyType::get());
    root.insert(std::string("state_dict"), c10::IValue(dict));
    const std::vector<char> bytes = torch::pickle_save(c10::IValue(root));
    WriteBinaryFile(path, bytes.data(), bytes.size());
  };
  write_ckpt(dir_ + "/plain.ckpt", expected_);
  EXPECT_EQ(Convert(dir_ + "/plain.ckpt", dir_ + "/plain.gpw"), 0);

  auto unknown = expected_;
  unknown["testing_metric.weight"] = torch::ones({3});
  write_ckpt(dir_ + "/unknown.ckpt", unknown);
  EXPECT_NE(Convert(dir_ + "/unknown.ckpt", dir_ + "/unknown.gpw"), 0);
  EXPECT_NE(ReadTextFile(dir_ + "/convert.txt").find("testing_metric.weight"), std::string::npos);

  auto missing = expected_;
  missing.erase("ist_net.backbone.layer3.1.bn2.running_var");
  write_ckpt(dir_ + "/missing.ckpt", missing);
  EXPECT_NE(Convert(dir_ + "/missing.ckpt", dir_ + "/missing.gpw"), 0);
  EXPECT_NE(ReadTextFile(dir_ + "/convert.txt").find("ist.backbone.layer3.1.bn2.running_var"), std::string::npos);

  auto misshaped = expected_;
  misshaped["ae_net.dinov2_model.blocks.1.mlp.fc2.weight"] = torch::zeros({64, 255});
  write_ckpt(dir_ + "/shape.ckpt", misshaped);
  EXPECT_NE(Convert(dir_ + "/shape.ckpt", dir_ + "/shape.gpw"), 0);
  EXPECT_NE(ReadTextFile(dir_ + "/convert.txt").find("blocks.1.mlp.fc2.weight"), std::string::npos);
  EXPECT_FALSE(FileExists(dir_ + "/shape.gpw"));

  EXPECT_NE(Convert(dir_ + "/absent.ckpt", dir_ + "/absent.gpw"), 0);
}

// scripts/set_weight_recommendations.py records what GigaPoseNetworks::Load reads back: a count of canonical crops,
// on (= 1), off (= 0), the coarse improvements; anything else is refused; the tensors are unchanged.
TEST_F(SyntheticCheckpoint, SetWeightRecommendationsWritesWhatLoadReads) {
  ASSERT_EQ(Convert(dir_ + "/synth.ckpt", dir_ + "/synth.gpw"), 0);
  auto set = [&](const std::string& args, const std::string& out) {
    return RunCommand(std::string(kPython) + " " + gigapose::testing::SourceDir() +
                          "/scripts/set_weight_recommendations.py " + dir_ + "/synth.gpw " + out + " " + args,
                      dir_ + "/set.txt");
  };
  ASSERT_EQ(set("--query-rotations 4 --canonical-inplane 2", dir_ + "/two.gpw"), 0);
  const auto two = GigaPoseNetworks::Load(dir_ + "/two.gpw", NetworkOptions{});
  EXPECT_EQ(two->recommended_query_rotations(), 4);
  EXPECT_EQ(two->recommended_canonical_inplane(), 2);
  EXPECT_FALSE(two->recommended_coarse_improvements());
  ASSERT_EQ(set("--canonical-inplane on --coarse-improvements on", dir_ + "/on.gpw"), 0);
  EXPECT_EQ(GigaPoseNetworks::Load(dir_ + "/on.gpw", NetworkOptions{})->recommended_canonical_inplane(), 1);
  EXPECT_TRUE(GigaPoseNetworks::Load(dir_ + "/on.gpw", NetworkOptions{})->recommended_coarse_improvements());
  ASSERT_EQ(set("--canonical-inplane off", dir_ + "/off.gpw"), 0);
  EXPECT_EQ(GigaPoseNetworks::Load(dir_ + "/off.gpw", NetworkOptions{})->recommended_canonical_inplane(), 0);
  EXPECT_NE(set("--canonical-inplane yes", dir_ + "/bad.gpw"), 0);
  EXPECT_FALSE(FileExists(dir_ + "/bad.gpw"));
  const WeightFile original = ReadWeightFile(dir_ + "/synth.gpw"), changed = ReadWeightFile(dir_ + "/two.gpw");
  ASSERT_EQ(original.tensors.size(), changed.tensors.size());
  for (const auto& [name, tensor] : original.tensors) EXPECT_TRUE(torch::equal(tensor, changed.tensors.at(name))) << name;
}

}  // namespace
}  // namespace gigapose
