#pragma once

// Where the shipped default model lives, so that commands work without --weights.

#include <string>

namespace gigapose {

// models/gigapose-lite.gpw beside the binary's source tree (found from /proc/self/exe: <repo>/build/gigapose ->
// <repo>/models/...), or the GIGAPOSE_WEIGHTS environment variable. Throws a clear error if none exists.
std::string DefaultWeightsPath();
std::string DefaultWeightsDescription();

}  // namespace gigapose
