#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/progress_bar.h"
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
