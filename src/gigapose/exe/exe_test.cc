#include <gtest/gtest.h>

#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "gigapose/exe/cli_io.h"
#include "gigapose/exe/cli_test_util.h"
#include "gigapose/exe/commands.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/option_registry.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

using testing::RunCli;

TEST(Cli, HelpAndUnknownCommand) {
  EXPECT_EQ(RunCli({"gigapose", "--help"}), 0);
  EXPECT_EQ(RunCli({"gigapose", "version"}), 0);
  EXPECT_NE(RunCli({"gigapose", "no-such-command"}), 0);
  EXPECT_NE(RunCli({"gigapose"}), 0);
}

TEST(Cli, EveryCommandHasHelp) {
  for (const Command& command : Commands()) {
    EXPECT_FALSE(command.summary.empty()) << command.name;
    if (command.name == "version") continue;
    EXPECT_EQ(RunCli({"gigapose", command.name, "--help"}), 0) << command.name;
  }
}

// The error of ParseCamera(spec) (fails the test if it returns).
std::string CameraError(const std::string& spec) {
  try {
    ParseCamera(spec);
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "ParseCamera('" << spec << "') did not throw gigapose::Error";
  return "";
}

// eval-model takes its estimator flags in its own spelling and in estimate's (the registry key), so a setting can
// be pasted from one command to the other: both parse and reach the missing weight file (exit 1), where an unknown
// flag is a parse error (CLI11's 109).
TEST(Cli, EvalModelTakesTheEstimatorFlagsInBothSpellings) {
  for (const char* spelling : {"dashed", "registry"}) {
    const bool dashed = std::string(spelling) == "dashed";
    EXPECT_EQ(RunCli({"gigapose", "eval-model", "--weights", "/nonexistent/w.gpw", "--out", "/nonexistent/out",
                      dashed ? "--query-rotations" : "--query_rotations", "4",
                      dashed ? "--canonical-inplane" : "--canonical_inplane", "1",
                      dashed ? "--coarse-improvements" : "--coarse_improvements", "1"}),
              1)
        << spelling;
  }
  EXPECT_EQ(RunCli({"gigapose", "eval-model", "--weights", "/nonexistent/w.gpw", "--out", "/nonexistent/out",
                    "--no_such_flag", "1"}),
            109);
}

// AddRegistryFlags binds each entry's flag to its field; with dashed aliases, both spellings set it, and the
// prefixes keep other entries out.
TEST(Cli, RegistryFlagsSetTheirFieldInEitherSpelling) {
  for (const bool dashed_aliases : {false, true}) {
    int angle_grid = 12, other = 1;
    OptionRegistry registry;
    registry.Add("angle_grid", &angle_grid, "cells per side");
    registry.Add("other_option", &other, "not wanted");
    CLI::App app;
    AddRegistryFlags(&app, &registry, {"angle_"}, dashed_aliases);
    app.parse("--angle_grid 14");
    EXPECT_EQ(angle_grid, 14);
    if (dashed_aliases) {
      app.parse("--angle-grid 9");
      EXPECT_EQ(angle_grid, 9);
    } else {
      EXPECT_THROW(app.parse("--angle-grid 9"), CLI::ParseError);
    }
    EXPECT_THROW(app.parse("--other_option 2"), CLI::ParseError);
    EXPECT_EQ(other, 1);
  }
}

// A dotted entry's dashed alias is its last part; a bool entry may be given without a value.
TEST(Cli, DottedAndBoolRegistryFlags) {
  bool refine_translation = false;
  double smoothing_deg = 0;
  OptionRegistry registry;
  registry.Add("ransac.refine_translation", &refine_translation, "least-squares translation");
  registry.Add("onboarding.inplane_smoothing_deg", &smoothing_deg, "degrees");
  CLI::App app;
  AddRegistryFlags(&app, &registry, {}, /*dashed_aliases=*/true);
  app.parse("--refine-translation --inplane-smoothing-deg 22.5");
  EXPECT_TRUE(refine_translation);
  EXPECT_EQ(smoothing_deg, 22.5);
  app.parse("--ransac.refine_translation false --onboarding.inplane_smoothing_deg 5");
  EXPECT_FALSE(refine_translation);
  EXPECT_EQ(smoothing_deg, 5);
  app.parse("--refine-translation true");
  EXPECT_TRUE(refine_translation);
  EXPECT_THROW(app.parse("--refine-translation 2"), gigapose::Error) << "a bool takes true or false";
}

TEST(ParseCamera, ReadsTheFourForms) {
  const std::string dir = gigapose::testing::CreateTestDir();
  EXPECT_DOUBLE_EQ(ParseCamera("572.4,573.5,325.2,242.0").fy, 573.5);
  WriteTextFile(dir + "/camera.json", R"({"fx": 572.4, "fy": 573.5, "cx": 325.2, "cy": 242.0, "width": 640,
                                          "height": 480.0})");
  const CameraIntrinsics camera = ParseCamera(dir + "/camera.json");
  EXPECT_EQ(camera.width, 640);
  EXPECT_EQ(camera.height, 480);
  WriteTextFile(dir + "/scene_camera.json", R"({"3": {"cam_K": [572.4, 0, 325.2, 0, 573.5, 242.0, 0, 0, 1]}})");
  EXPECT_DOUBLE_EQ(ParseCamera(dir + "/scene_camera.json:3").cx, 325.2);
  EXPECT_DOUBLE_EQ(ParseCamera(dir + "/scene_camera.json", 64, 48).cy, 242.0);
  EXPECT_EQ(ParseCamera(dir + "/scene_camera.json", 64, 48).width, 64);
}

// Fuzzing regressions (docs/FUZZING.md; the inputs are also in fuzz/corpus/camera/).
TEST(ParseCamera, FuzzBadNumbersAreGigaposeErrorsNamingTheSpec) {
  // The message named the item only ("'573.5?043' is not a number").
  const std::string spec = "572.4114,573.5?043,325.2611,242.04899";
  EXPECT_NE(CameraError(spec).find(spec), std::string::npos) << CameraError(spec);
  // std::out_of_range escaped from std::stod.
  EXPECT_NE(CameraError("1e999,1,1,1").find("out of the range"), std::string::npos);
  EXPECT_NE(CameraError("1,1,nan,1").find("not a finite number"), std::string::npos);
  // A width of 1e300 was converted to int with undefined behaviour; 2.5 was truncated.
  const std::string dir = gigapose::testing::CreateTestDir();
  const std::string path = dir + "/camera.json";
  WriteTextFile(path, R"({"fx": 1, "fy": 1, "cx": 0, "cy": 0, "width": 1e300})");
  EXPECT_NE(CameraError(path).find("'width' must be a non-negative integer"), std::string::npos) << CameraError(path);
  EXPECT_NE(CameraError(path).find(path), std::string::npos);
  WriteTextFile(path, R"({"0": {"cam_K": [1, 0, 0, 0, 1, 0, 0, 0, 1], "height": 2.5}})");
  EXPECT_NE(CameraError(path + ":0").find("'height'"), std::string::npos) << CameraError(path + ":0");
}

}  // namespace
}  // namespace gigapose
