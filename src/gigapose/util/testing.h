#pragma once

// Test helpers: where the repository and ../shared are, and fresh scratch directories.

#include <string>

namespace gigapose::testing {

// The repository root (GIGAPOSE_SOURCE_DIR environment variable, set by CTest, or the configure-time path).
std::string SourceDir();
// ../shared beside the repository (or GIGAPOSE_SHARED_DIR). Throws if it does not exist.
std::string SharedDir();
// Creates an empty, unique directory under the system temp dir for the current test.
std::string CreateTestDir();

}  // namespace gigapose::testing
