#include "gigapose/util/testing.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <random>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose::testing {

namespace fs = std::filesystem;

std::string SourceDir() {
  if (const char* dir = std::getenv("GIGAPOSE_SOURCE_DIR")) return dir;
  return GIGAPOSE_SOURCE_DIR;
}

std::string SharedDir() {
  std::string dir;
  if (const char* env = std::getenv("GIGAPOSE_SHARED_DIR")) {
    dir = env;
  } else {
    dir = (fs::path(SourceDir()) / ".." / "shared").lexically_normal().string();
  }
  GP_CHECK(DirExists(dir)) << "the shared data folder '" << dir
                           << "' does not exist (tests need ../shared beside the repo, or GIGAPOSE_SHARED_DIR)";
  return dir;
}

std::string CreateTestDir() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "test";
  std::random_device device;
  const fs::path dir = fs::temp_directory_path() / ("gigapose_test_" + name + "_" + std::to_string(device()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

}  // namespace gigapose::testing
