#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "gigapose/exe/commands.h"

namespace gigapose {
namespace {

int RunCli(std::vector<std::string> args) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  return RunGigaPose(static_cast<int>(argv.size()), argv.data());
}

TEST(Cli, HelpAndUnknownCommand) {
  EXPECT_EQ(RunCli({"gigapose", "--help"}), 0);
  EXPECT_EQ(RunCli({"gigapose", "version"}), 0);
  EXPECT_NE(RunCli({"gigapose", "no-such-command"}), 0);
  EXPECT_NE(RunCli({"gigapose"}), 0);
}

TEST(Cli, EveryCommandHasHelp) {
  for (const Command& command : Commands()) {
    EXPECT_FALSE(command.summary.empty()) << command.name;
    if (command.name == "version") continue;
    EXPECT_EQ(RunCli({"gigapose", command.name, "--help"}), 0) << command.name;
  }
}

}  // namespace
}  // namespace gigapose
