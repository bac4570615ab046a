#include "gigapose/bop/example_image.h"

#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

const std::string kExample = "examples/lmo_obj5";

TEST(ExampleImage, LoadsTheShippedExample) {
  const ExampleImage example = LoadExampleImage(JoinPaths(testing::SourceDir(), kExample));
  EXPECT_EQ(example.name, "LM-O scene 2 image 3 obj_000005");
  EXPECT_EQ(example.rgb.cols, 640);
  EXPECT_EQ(example.rgb.rows, 480);
  EXPECT_EQ(example.mask.size(), example.rgb.size());
  EXPECT_GT(cv::countNonZero(example.mask), 100);
  EXPECT_DOUBLE_EQ(example.camera.fx, 572.4114);
  EXPECT_GT(example.diameter_mm, 0);
  EXPECT_GT(example.mesh.faces.size(), 0u);
  // A rotation (BOP prints 8 decimals: orthogonal to ~1e-4), and the object in front of the camera (mm).
  EXPECT_NEAR((example.cam_from_obj.rotation * example.cam_from_obj.rotation.transpose() -
               Eigen::Matrix3d::Identity()).norm(), 0, 1e-3);
  EXPECT_GT(example.cam_from_obj.translation.z(), 100);
}

// A copy of the shipped example whose example.json has `key` (a JSON pointer) set to `value`; returns the error
// LoadExampleImage throws on it (fails the test if it returns).
std::string ErrorWithField(const std::string& pointer, const nlohmann::json& value) {
  const std::string source = JoinPaths(testing::SourceDir(), kExample);
  const std::string dir = testing::CreateTestDir();
  for (const auto& entry : std::filesystem::directory_iterator(source)) {
    std::filesystem::copy_file(entry.path(), std::filesystem::path(dir) / entry.path().filename());
  }
  nlohmann::json example = ReadJsonFile(JoinPaths(dir, "example.json"));
  example[nlohmann::json::json_pointer(pointer)] = value;
  WriteTextFile(JoinPaths(dir, "example.json"), example.dump());
  try {
    LoadExampleImage(dir);
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("example.json"), std::string::npos) << message;
    return message;
  }
  ADD_FAILURE() << "LoadExampleImage accepted " << pointer << " = " << value.dump();
  return "";
}

// Fuzzing regressions 23-25 (docs/FUZZING.md).
TEST(ExampleImage, FuzzBadFieldsAreErrorsNamingTheFile) {
  EXPECT_NE(ErrorWithField("/obj_id", 1e300).find("'obj_id' must be an integer"), std::string::npos);
  EXPECT_NE(ErrorWithField("/im_id", 2.5).find("'im_id'"), std::string::npos);
  EXPECT_NE(ErrorWithField("/model_info/diameter", -1).find("diameter must be > 0"), std::string::npos);
  EXPECT_NE(ErrorWithField("/cam_K/0", 0).find("cam_K"), std::string::npos);
  EXPECT_NE(ErrorWithField("/cam_t_m2c", nlohmann::json::array({1, 2})).find("cam_t_m2c must be 3 numbers"), std::string::npos);
}

TEST(ExampleImage, MissingFolderNamesTheFile) {
  try {
    LoadExampleImage("/nonexistent/example");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/example/example.json"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace gigapose
