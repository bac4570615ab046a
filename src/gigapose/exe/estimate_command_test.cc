// End-to-end CLI test of `gigapose onboard` + `gigapose estimate` on the shipped LM-O example, with small
// random-initialised networks (the plumbing, file formats and error paths; pose accuracy is tested elsewhere).
#include <algorithm>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gigapose/exe/cli_test_util.h"
#include "gigapose/exe/commands.h"
#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/nn/random_weights_testing.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

using testing::RunCli;

std::string Example(const std::string& name) {
  return JoinPaths(testing::SourceDir(), "examples/lmo_obj5/" + name);
}

std::string MakeRandomWeights(const std::string& dir) {
  return testing::WriteTinyRandomWeights(JoinPaths(dir, "tiny.gpw"));
}

TEST(EstimateCommand, OnboardThenEstimateTheLmoExample) {
  const std::string dir = testing::CreateTestDir();
  const std::string weights = MakeRandomWeights(dir);
  const std::string bank = JoinPaths(dir, "obj5.bank");
  ASSERT_EQ(RunCli({"gigapose", "onboard", "--mesh", Example("obj_000005.ply"), "--out", bank, "--weights", weights,
                    "--level", "0", "--no-progress"}),
            0);
  ASSERT_TRUE(FileExists(bank));
  const std::string out = JoinPaths(dir, "pose.json"), vis = JoinPaths(dir, "vis.png");
  const int rc = RunCli({"gigapose", "estimate", "--bank", bank, "--image", Example("rgb_000003.png"), "--mask",
                         Example("mask_visib_000003_000001.png"), "--camera", Example("example.json"), "--weights",
                         weights, "--out", out, "--vis", vis, "--gt", Example("example.json")});
  EXPECT_TRUE(rc == 0 || rc == 2) << rc;  // random weights: a pose or a reported failure, never a crash
  const nlohmann::json result = ReadJsonFile(out);
  EXPECT_TRUE(result.contains("success"));
  EXPECT_TRUE(result.contains("timings_ms"));
  EXPECT_EQ(result["success"].get<bool>(), rc == 0);
  if (rc == 0) {
    EXPECT_EQ(result["pose"]["cam_R_m2c"].size(), 9u);
    EXPECT_EQ(result["pose"]["cam_t_m2c"].size(), 3u);
  }
  EXPECT_TRUE(FileExists(vis));

  // With the render-and-match refiner on the top 2 hypotheses (the mesh comes from the bank's recorded path): the
  // coarse pose, every candidate's iterations and verification terms are reported beside the final pose, whose
  // score is the best candidate's verification score.
  const std::string refined = JoinPaths(dir, "refined.json");
  const int refined_rc = RunCli({"gigapose", "estimate", "--bank", bank, "--image", Example("rgb_000003.png"),
                                 "--mask", Example("mask_visib_000003_000001.png"), "--camera",
                                 Example("example.json"), "--weights", weights, "--out", refined, "--refine", "2",
                                 "--hypotheses", "2", "--similarity.k", "3"});
  EXPECT_EQ(refined_rc, rc);
  const nlohmann::json r = ReadJsonFile(refined);
  EXPECT_LE(r["hypotheses"].size(), 3u) << "--similarity.k 3 keeps 3 templates";
  ASSERT_TRUE(r.contains("refinement"));
  const nlohmann::json& candidates = r["refinement"]["candidates"];
  ASSERT_EQ(candidates.size(), std::min<size_t>(2, r["hypotheses"].size()));
  for (const nlohmann::json& c : candidates) {
    EXPECT_LE(c["iterations"].size(), 2u);
    for (const char* term : {"mask_iou", "feature_agreement", "inlier_ratio", "score"}) {
      EXPECT_TRUE(c["verification"].contains(term)) << term;
    }
    EXPECT_GE(c["verification"]["mask_iou"].get<double>(), 0.0);
    EXPECT_LE(c["verification"]["mask_iou"].get<double>(), 1.0);
  }
  const int best = r["refinement"]["best"].get<int>();
  ASSERT_GE(best, 0);
  EXPECT_TRUE(r.contains("coarse_pose"));
  EXPECT_DOUBLE_EQ(r["score"].get<double>(), candidates[best]["verification"]["score"].get<double>());
  for (const nlohmann::json& c : candidates) {
    EXPECT_LE(c["verification"]["score"].get<double>(), r["score"].get<double>()) << "the best candidate wins";
  }
  EXPECT_NE(RunCli({"gigapose", "estimate", "--bank", bank, "--image", Example("rgb_000003.png"), "--mask",
                    Example("mask_visib_000003_000001.png"), "--camera", Example("example.json"), "--weights",
                    weights, "--refine", "-1"}),
            0);
  EXPECT_NE(RunCli({"gigapose", "estimate", "--bank", bank, "--image", Example("rgb_000003.png"), "--mask",
                    Example("mask_visib_000003_000001.png"), "--camera", Example("example.json"), "--weights",
                    weights, "--similarity.k", "many"}),
            0)
      << "a bad option value is an error";

  // Bad input: clear errors, exit code 1.
  EXPECT_EQ(RunCli({"gigapose", "estimate", "--bank", bank, "--image", JoinPaths(dir, "missing.png"), "--mask",
                    Example("mask_visib_000003_000001.png"), "--camera", Example("example.json"), "--weights",
                    weights}),
            1);
  EXPECT_EQ(RunCli({"gigapose", "estimate", "--bank", bank, "--image", Example("rgb_000003.png"), "--bbox",
                    "10,10,50,50", "--camera", "572,0,320,240", "--weights", weights}),
            1);
  EXPECT_EQ(RunCli({"gigapose", "estimate", "--bank", JoinPaths(dir, "missing.bank"), "--image",
                    Example("rgb_000003.png"), "--bbox", "10,10,50,50", "--camera", "572,573,320,240", "--weights",
                    weights}),
            1);
  EXPECT_EQ(RunCli({"gigapose", "estimate", "--bank", bank, "--image", Example("rgb_000003.png"), "--bbox",
                    "900,10,50,50", "--camera", "572,573,320,240", "--weights", weights}),
            1);
  EXPECT_EQ(RunCli({"gigapose", "onboard", "--mesh", JoinPaths(dir, "missing.ply"), "--out", bank, "--weights",
                    weights}),
            1);
}

}  // namespace
}  // namespace gigapose
