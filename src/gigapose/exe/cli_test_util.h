#pragma once

// Test helper: runs `gigapose <args...>` in-process (args[0] is the program name) and returns its exit code.

#include <string>
#include <vector>

#include "gigapose/exe/commands.h"

namespace gigapose::testing {

inline int RunCli(std::vector<std::string> args) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  return RunGigaPose(static_cast<int>(argv.size()), argv.data());
}

}  // namespace gigapose::testing
