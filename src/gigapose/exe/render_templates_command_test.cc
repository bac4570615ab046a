// CLI tests of `gigapose render-templates`: error paths leave no output; a small run writes everything.

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "gigapose/exe/cli_test_util.h"
#include "gigapose/exe/commands.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/mesh/triangle_mesh.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

using testing::RunCli;

int CountEntries(const std::string& dir) {
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    (void)entry;
    ++n;
  }
  return n;
}

TEST(RenderTemplatesCommand, Help) { EXPECT_EQ(RunCli({"gigapose", "render-templates", "--help"}), 0); }

TEST(RenderTemplatesCommand, MissingMeshLeavesNoOutput) {
  const std::string root = testing::CreateTestDir();
  const std::string out = JoinPaths(root, "templates");
  EXPECT_NE(RunCli({"gigapose", "render-templates", "--mesh", JoinPaths(root, "no_such.ply"), "--out", out}), 0);
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_EQ(CountEntries(root), 0);
  // Missing required options.
  EXPECT_NE(RunCli({"gigapose", "render-templates", "--out", out}), 0);
}

TEST(RenderTemplatesCommand, MeshWithoutFacesFails) {
  const std::string root = testing::CreateTestDir();
  const std::string mesh = JoinPaths(root, "points.ply");
  WriteTextFile(mesh,
                "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                "end_header\n0 0 0\n10 0 0\n0 10 0\n");
  const std::string out = JoinPaths(root, "templates");
  EXPECT_NE(RunCli({"gigapose", "render-templates", "--mesh", mesh, "--out", out}), 0);
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(RenderTemplatesCommand, UnitRuleAndBadOptions) {
  const std::string root = testing::CreateTestDir();
  // A 0.1 mm box: a file in metres read as mm breaks the unit rule.
  const std::string tiny = JoinPaths(root, "tiny.ply");
  SaveMeshPly(tiny, MakeBoxMesh(Eigen::Vector3f(0.1f, 0.1f, 0.1f)));
  const std::string out = JoinPaths(root, "templates");
  EXPECT_NE(RunCli({"gigapose", "render-templates", "--mesh", tiny, "--out", out}), 0);
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_NE(RunCli({"gigapose", "render-templates", "--mesh", tiny, "--out", out, "--level", "5"}), 0);
  EXPECT_NE(RunCli({"gigapose", "render-templates", "--mesh", tiny, "--out", out, "--units", "inch"}), 0);
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_EQ(CountEntries(root), 1);  // only tiny.ply
}

TEST(RenderTemplatesCommand, RendersAndRefusesNonEmptyOutput) {
  const std::string root = testing::CreateTestDir();
  const std::string mesh = JoinPaths(root, "box.ply");
  SaveMeshPly(mesh, MakeBoxMesh(Eigen::Vector3f(60, 40, 80), Eigen::Vector3f(0.2f, 0.6f, 0.3f)));
  const std::string out = JoinPaths(root, "templates");
  const std::string sheet = JoinPaths(root, "sheet.png");
  ASSERT_EQ(RunCli({"gigapose", "render-templates", "--mesh", mesh, "--out", out, "--level", "0", "--crops",
                    "--contact-sheet", sheet}),
            0);
  EXPECT_TRUE(FileExists(JoinPaths(out, "poses.json")));
  EXPECT_TRUE(FileExists(JoinPaths(out, "000041.png")));
  EXPECT_TRUE(FileExists(JoinPaths(out, "000041_depth.png")));
  EXPECT_FALSE(FileExists(JoinPaths(out, "000042.png")));
  EXPECT_TRUE(FileExists(JoinPaths(out, "crops/000041.png")));
  EXPECT_TRUE(FileExists(sheet));
  EXPECT_EQ(CountEntries(root), 3);  // box.ply, templates, sheet.png: no temporaries
  const int files = CountEntries(out);
  // A second run into the non-empty directory fails and leaves it as it was.
  EXPECT_NE(RunCli({"gigapose", "render-templates", "--mesh", mesh, "--out", out, "--level", "0"}), 0);
  EXPECT_EQ(CountEntries(out), files);
  EXPECT_EQ(RunCli({"gigapose", "render-templates", "--mesh", mesh, "--out", out, "--level", "0", "--overwrite"}), 0);
  EXPECT_FALSE(FileExists(JoinPaths(out, "crops.json")));
  EXPECT_EQ(CountEntries(root), 3);
}

}  // namespace
}  // namespace gigapose
