#pragma once

// Test helpers: where the repository, its testdata/ and ../shared are, and fresh scratch directories.
//
// The suite runs from a clone alone: the fixtures the parity and metric tests need live in <repo>/testdata
// (testdata/README.md gives their provenance). Data the repository cannot hold (the lmo-mini images and meshes, the
// YCB-V / T-LESS models, the full-size reference fixtures) stay in ../shared; a test that needs them reports itself
// skipped, naming what is missing, when the folder or the file is absent:
//
//   TEST(Foo, UsesLmoMini) {
//     GIGAPOSE_SKIP_WITHOUT_SHARED("data/lmo-mini");
//     const std::string dir = testing::SharedPath("data/lmo-mini");
//     ...

#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace gigapose::testing {

// The repository root (GIGAPOSE_SOURCE_DIR environment variable, set by CTest, or the configure-time path).
std::string SourceDir();
// <repo>/testdata/<relative>. Throws if it does not exist (the repository must hold it).
std::string TestDataPath(const std::string& relative);

// Where the shared data folder is looked for: GIGAPOSE_SHARED_DIR, else ../shared beside the repository.
std::string SharedDirCandidate();
// Whether that folder exists.
bool HasSharedDir();
// The folder if it exists, else "".
std::string SharedDirOrEmpty();
// <shared>/<relative> if it exists, else "".
std::string SharedPathOrEmpty(const std::string& relative);
// "" if <shared>/<relative> exists, else the skip message naming what is missing and where it was looked for.
std::string MissingSharedMessage(const std::string& relative);
// <shared>/<relative>. Throws (naming the path) if it does not exist: call it after GIGAPOSE_SKIP_WITHOUT_SHARED.
std::string SharedPath(const std::string& relative);
// The shared folder. Throws if it does not exist (kept for callers that have not moved to the functions above).
std::string SharedDir();

// A reference fixture in two forms: the in-repository subset (source "repo": testdata/<repo_relative>) and the
// full official file (source "shared": <shared>/<shared_relative>). Returns the path, or "" for "shared" when the
// file is absent (the caller skips with MissingSharedMessage(shared_relative)).
std::string FixturePath(const std::string& source, const std::string& repo_relative,
                        const std::string& shared_relative);
// The two sources, for INSTANTIATE_TEST_SUITE_P(..., ::testing::ValuesIn(FixtureSources())).
inline std::vector<std::string> FixtureSources() { return {"repo", "shared"}; }

// Creates an empty, unique directory under the system temp dir for the current test.
std::string CreateTestDir();

}  // namespace gigapose::testing

// Skips the current test (GTEST_SKIP; use it in a test body or SetUp) when <shared>/<relative> is absent, with a
// message naming the missing path. More text can be streamed after it.
#define GIGAPOSE_SKIP_WITHOUT_SHARED(relative)                                                               \
  if (const std::string gigapose_missing_shared_ = ::gigapose::testing::MissingSharedMessage(relative);      \
      gigapose_missing_shared_.empty()) {                                                                    \
  } else                                                                                                     \
    GTEST_SKIP() << gigapose_missing_shared_
