// The README's main command (gigapose demo) on random tiny weights: it runs end to end, prints, and writes its
// pictures and summary; bad input is a clear error.

#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "gigapose/exe/cli_test_util.h"
#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/nn/random_weights_testing.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

using testing::RunCli;

TEST(DemoCommand, EstimatesTheRealAndTheSyntheticCaseAndWritesThePictures) {
  const std::string dir = testing::CreateTestDir();
  const std::string weights = testing::WriteTinyRandomWeights(JoinPaths(dir, "tiny.gpw"));
  const std::string example = JoinPaths(testing::SourceDir(), "examples/lmo_obj5");
  const std::string out = JoinPaths(dir, "demo");
  ASSERT_EQ(RunCli({"gigapose", "demo", "--weights", weights, "--example", example, "--out", out, "--level", "0"}), 0);
  for (const char* file : {"lmo_estimate.png", "synthetic_estimate.png", "templates.png", "demo.json"}) {
    EXPECT_TRUE(FileExists(JoinPaths(out, file))) << file;
  }
  const nlohmann::json summary = ReadJsonFile(JoinPaths(out, "demo.json"));
  ASSERT_EQ(summary["cases"].size(), 2u);
  for (const nlohmann::json& c : summary["cases"]) {
    // Random weights: a pose with its errors, or a failure with its reason; never nothing.
    EXPECT_TRUE(c["success"].get<bool>() ? c.contains("errors") : c.contains("failure_reason")) << c.dump();
    EXPECT_GT(c["timings_ms"]["total"].get<double>(), 0);
  }
  // --refine: each case with a hypothesis also reports the refined, verified pose and its errors.
  const std::string refined = JoinPaths(dir, "demo_refined");
  ASSERT_EQ(RunCli({"gigapose", "demo", "--weights", weights, "--example", example, "--out", refined, "--level", "0",
                    "--refine", "1"}),
            0);
  for (const nlohmann::json& c : ReadJsonFile(JoinPaths(refined, "demo.json"))["cases"]) {
    if (!c["hypotheses"].empty()) {
      EXPECT_TRUE(c.contains("refined_errors")) << c.dump();
      EXPECT_TRUE(c.contains("refinement")) << c.dump();
    }
  }
  EXPECT_EQ(RunCli({"gigapose", "demo", "--weights", weights, "--example", JoinPaths(dir, "missing"), "--out", out}), 1);
  EXPECT_EQ(RunCli({"gigapose", "demo", "--weights", JoinPaths(dir, "missing.gpw"), "--example", example, "--out",
                    out}),
            1);
}

// The shipped default model (docs/MODEL.md): present, within the 30 MB budget, loadable by the production path
// with the recommendations measured for it (bf16; the angle search over 16 angles, which replaces the 4 in-plane
// rotated query crops that --angle_search 0 runs, 1 canonical crop and the coarse improvements: docs/MODEL.md
// "Against issue 12's bar"), and the README's main job runs on it.
TEST(DemoCommand, RunsOnTheShippedDefaultModel) {
  const std::string weights = JoinPaths(testing::SourceDir(), "models/gigapose-lite.gpw");
  ASSERT_TRUE(FileExists(weights)) << weights;
  EXPECT_LE(std::filesystem::file_size(weights), 30u * 1000 * 1000);
  const std::unique_ptr<GigaPoseNetworks> networks = GigaPoseNetworks::Load(weights, NetworkOptions());
  EXPECT_NE(networks->Description().find("F_ae ResNet"), std::string::npos);
  EXPECT_NE(networks->Description().find("bf16"), std::string::npos) << networks->Description();
  EXPECT_EQ(networks->recommended_query_rotations(), 4);
  EXPECT_EQ(networks->recommended_canonical_inplane(), 1);
  EXPECT_TRUE(networks->recommended_coarse_improvements());
  EXPECT_EQ(networks->recommended_angle_search(), 16);
  const std::string out = JoinPaths(testing::CreateTestDir(), "demo");
  ASSERT_EQ(RunCli({"gigapose", "demo", "--weights", weights, "--example",
                    JoinPaths(testing::SourceDir(), "examples/lmo_obj5"), "--out", out, "--level", "0"}),
            0);
  const nlohmann::json summary = ReadJsonFile(JoinPaths(out, "demo.json"));
  ASSERT_EQ(summary["cases"].size(), 2u);
  for (const nlohmann::json& c : summary["cases"]) {
    EXPECT_TRUE(c["success"].get<bool>() ? c.contains("errors") : c.contains("failure_reason")) << c.dump();
  }
}

}  // namespace
}  // namespace gigapose
