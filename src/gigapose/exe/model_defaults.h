#pragma once

// Where the shipped default model lives, so that commands work without --weights.

#include <string>

namespace gigapose {

// models/gigapose-lite.gpw beside the binary's source tree (found from /proc/self/exe: <repo>/build/gigapose ->
// <repo>/models/...), or the GIGAPOSE_WEIGHTS environment variable. Throws a clear error if none exists.
std::string DefaultWeightsPath();
std::string DefaultWeightsDescription();

// `relative` (a path relative to the repository root, e.g. "examples/lmo_obj5" or "../shared/data/models")
// resolved from the binary's location (<repo>/build/gigapose or a test binary below build/, up to 6 levels up);
// empty if it exists nowhere.
std::string FindInRepository(const std::string& relative);

}  // namespace gigapose
