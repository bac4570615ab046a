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

std::string TestDataPath(const std::string& relative) {
  const std::string path = (fs::path(SourceDir()) / "testdata" / relative).lexically_normal().string();
  GP_CHECK(fs::exists(path)) << "the repository's test data '" << path << "' does not exist";
  return path;
}

std::string SharedDirCandidate() {
  if (const char* env = std::getenv("GIGAPOSE_SHARED_DIR")) return env;
  return (fs::path(SourceDir()) / ".." / "shared").lexically_normal().string();
}

bool HasSharedDir() { return DirExists(SharedDirCandidate()); }

std::string SharedDirOrEmpty() { return HasSharedDir() ? SharedDirCandidate() : std::string(); }

std::string SharedPathOrEmpty(const std::string& relative) {
  if (!HasSharedDir()) return "";
  const std::string path = (fs::path(SharedDirCandidate()) / relative).lexically_normal().string();
  return fs::exists(path) ? path : std::string();
}

std::string MissingSharedMessage(const std::string& relative) {
  if (!SharedPathOrEmpty(relative).empty()) return "";
  const std::string dir = SharedDirCandidate();
  std::string message = "needs " + relative + " of the shared data folder (../shared/" + relative +
                        " beside the repository, or GIGAPOSE_SHARED_DIR); ";
  if (!HasSharedDir()) return message + "the folder '" + dir + "' does not exist";
  return message + "'" + (fs::path(dir) / relative).lexically_normal().string() + "' does not exist";
}

std::string SharedPath(const std::string& relative) {
  const std::string path = SharedPathOrEmpty(relative);
  GP_CHECK(!path.empty()) << MissingSharedMessage(relative);
  return path;
}

std::string SharedDir() {
  const std::string dir = SharedDirCandidate();
  GP_CHECK(DirExists(dir)) << "the shared data folder '" << dir
                           << "' does not exist (tests need ../shared beside the repo, or GIGAPOSE_SHARED_DIR)";
  return dir;
}

std::string FixturePath(const std::string& source, const std::string& repo_relative,
                        const std::string& shared_relative) {
  if (source == "repo") return TestDataPath(repo_relative);
  GP_CHECK(source == "shared") << "fixture source '" << source << "' is neither 'repo' nor 'shared'";
  return SharedPathOrEmpty(shared_relative);
}

std::string CreateTestDir() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "test";
  // Parameterised names hold '/'.
  for (char& c : name) {
    if (c == '/') c = '_';
  }
  std::random_device device;
  const fs::path dir = fs::temp_directory_path() / ("gigapose_test_" + name + "_" + std::to_string(device()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

}  // namespace gigapose::testing
