#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "gigapose/exe/cli_test_util.h"
#include "gigapose/exe/commands.h"

namespace gigapose {
namespace {

using testing::RunCli;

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
