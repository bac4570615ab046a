#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/option_registry.h"
#include "gigapose/util/progress_bar.h"
#include "gigapose/util/runtime_env.h"
#include "gigapose/util/statistics.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

TEST(Check, ThrowsWithMessageAndCondition) {
  const int value = 3;
  try {
    GP_CHECK(value < 0) << "value must be negative, got " << value;
    FAIL() << "GP_CHECK did not throw";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("value must be negative, got 3"), std::string::npos) << what;
    EXPECT_NE(what.find("value < 0"), std::string::npos) << what;
  }
}

TEST(Check, PassingCheckDoesNotThrow) { EXPECT_NO_THROW(GP_CHECK(1 + 1 == 2) << "math"); }

TEST(File, MissingFileErrorNamesThePath) {
  try {
    ReadBinaryFile("/nonexistent/dir/file.bin");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/file.bin"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos);
  }
}

TEST(File, WriteReadRoundTripAndHash) {
  const std::string dir = testing::CreateTestDir();
  const std::string path = JoinPaths(dir, "a.txt");
  WriteTextFile(path, "hello");
  EXPECT_EQ(ReadTextFile(path), "hello");
  EXPECT_FALSE(FileExists(path + ".tmp"));
  EXPECT_EQ(HashFile(path), HashBytes("hello", 5));
  EXPECT_NE(HashBytes("hello", 5), HashBytes("hellp", 5));
}

TEST(File, JsonRoundTripAndParseErrorNamesFile) {
  const std::string dir = testing::CreateTestDir();
  const std::string path = JoinPaths(dir, "a.json");
  WriteJsonFile(path, nlohmann::json{{"k", 1}});
  EXPECT_EQ(ReadJsonFile(path)["k"], 1);
  WriteTextFile(path, "{not json");
  try {
    ReadJsonFile(path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  }
}

TEST(File, CreateDirsRejectsUnwritable) {
  EXPECT_THROW(CreateDirs("/proc/gigapose_cannot_exist"), Error);
}

TEST(ProgressBar, CountsToTotal) {
  ProgressBar bar("test", 5, /*enabled=*/false);
  for (int i = 0; i < 7; ++i) bar.Tick();
  EXPECT_EQ(bar.done(), 5);
  EXPECT_EQ(FormatDuration(75), "1m15s");
}

TEST(RuntimeEnvironment, OmpWaitPolicyIsPassiveInTests) {
  const char* policy = std::getenv("OMP_WAIT_POLICY");
  ASSERT_NE(policy, nullptr);
  EXPECT_STREQ(policy, "passive");
}

// The malloc tuning applies unless the user chose glibc's own settings (or asked for the defaults).
TEST(RuntimeEnvironment, ConfigureAllocatorLeavesTheUsersMallocSettingsAlone) {
  ASSERT_EQ(std::getenv("MALLOC_MMAP_THRESHOLD_"), nullptr) << "run this test without glibc malloc variables";
  ASSERT_EQ(std::getenv("MALLOC_TRIM_THRESHOLD_"), nullptr);
  ASSERT_EQ(std::getenv("MALLOC_TOP_PAD_"), nullptr);
  ASSERT_EQ(std::getenv("GIGAPOSE_DEFAULT_MALLOC"), nullptr);
  EXPECT_TRUE(ConfigureAllocator());
  setenv("MALLOC_TOP_PAD_", "0", 1);
  EXPECT_FALSE(ConfigureAllocator());
  unsetenv("MALLOC_TOP_PAD_");
  setenv("GIGAPOSE_DEFAULT_MALLOC", "1", 1);
  EXPECT_FALSE(ConfigureAllocator());
  unsetenv("GIGAPOSE_DEFAULT_MALLOC");
}

}  // namespace
}  // namespace gigapose

#include "gigapose/util/half.h"

namespace gigapose {
namespace {

TEST(Half, RoundTripAndRounding) {
  for (float v : {0.0f, 1.0f, -2.5f, 0.333251953125f, 65504.0f, 6.1035156e-05f, 5.9604645e-08f}) {
    EXPECT_EQ(HalfToFloat(FloatToHalf(v)), v) << v;
  }
  EXPECT_EQ(FloatToHalf(1.0f), 0x3c00);
  EXPECT_EQ(FloatToHalf(-2.0f), 0xc000);
  // 1 + 2^-11 is halfway between 1 and 1 + 2^-10: rounds to even (1).
  EXPECT_EQ(HalfToFloat(FloatToHalf(1.0f + 1.0f / 2048)), 1.0f);
  EXPECT_NEAR(HalfToFloat(FloatToHalf(0.1f)), 0.1f, 1e-4);
  EXPECT_TRUE(std::isinf(HalfToFloat(FloatToHalf(1e6f))));
}

TEST(Statistics, MedianOfOddEvenAndEmpty) {
  EXPECT_DOUBLE_EQ(Median({3, 1, 2}), 2);
  EXPECT_DOUBLE_EQ(Median({4, 1, 3, 2}), 2.5);
  EXPECT_DOUBLE_EQ(Median({7}), 7);
  EXPECT_TRUE(std::isnan(Median({})));
}

}  // namespace
}  // namespace gigapose

namespace gigapose {
namespace {

struct Nested {
  int k = 5;
  double threshold = 0.5;
  bool flag = false;
  std::string method = "one";
  std::vector<double> values = {1, 2};
  nlohmann::json blob;
};

OptionRegistry MakeRegistry(Nested* n) {
  OptionRegistry r;
  r.Add("similarity.k", &n->k, "top-K");
  r.Add("similarity.threshold", &n->threshold, "threshold");
  r.Add("flag", &n->flag, "a flag");
  r.Add("ransac.method", &n->method, "method");
  r.Add("values", &n->values, "a list");
  r.Add("architecture", &n->blob, "any JSON");
  return r;
}

TEST(OptionRegistry, ReadsAndWritesNestedJsonAndFlagText) {
  Nested n;
  OptionRegistry r = MakeRegistry(&n);
  nlohmann::json j = r.ToJson();
  EXPECT_EQ(j["similarity"]["k"], 5);
  EXPECT_EQ(j["ransac"]["method"], "one");
  EXPECT_FALSE(j.contains("architecture")) << "a null json field is omitted";
  r.FromJson({{"similarity", {{"k", 7}}}, {"flag", true}, {"architecture", {{"ae", {{"type", "resnet"}}}}}}, "cfg");
  EXPECT_EQ(n.k, 7);
  EXPECT_DOUBLE_EQ(n.threshold, 0.5) << "missing keys keep their values";
  EXPECT_TRUE(n.flag);
  EXPECT_EQ(n.blob["ae"]["type"], "resnet");
  r.Set("similarity.threshold", "0.25");
  r.Set("ransac.method", "kabsch");
  r.Set("values", "3,4.5");
  EXPECT_DOUBLE_EQ(n.threshold, 0.25);
  EXPECT_EQ(n.method, "kabsch");
  EXPECT_EQ(n.values, (std::vector<double>{3, 4.5}));
  Nested copy;
  OptionRegistry other = MakeRegistry(&copy);
  other.FromJson(r.ToJson(), "round trip");
  EXPECT_EQ(other.ToJson(), r.ToJson());
}

TEST(OptionRegistry, RejectsUnknownKeysAndWrongTypesNamingThem) {
  Nested n;
  OptionRegistry r = MakeRegistry(&n);
  auto message = [&](const nlohmann::json& j) {
    try {
      r.FromJson(j, "config.json");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message({{"similarity", {{"kk", 1}}}}).find("similarity.kk"), std::string::npos);
  EXPECT_NE(message({{"similarity", {{"k", "five"}}}}).find("similarity.k"), std::string::npos);
  EXPECT_NE(message({{"ransac", 3}}).find("config.json"), std::string::npos);
  EXPECT_THROW(r.Set("similarity.k", "many"), Error);
  EXPECT_THROW(r.Set("nonexistent", "1"), Error);
  EXPECT_THROW(r.Add("flag", &n.flag, "twice"), Error);
}

}  // namespace
}  // namespace gigapose
