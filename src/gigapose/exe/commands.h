#pragma once

// Subcommands of the `gigapose` binary. Each is `int RunXxx(int argc, char** argv)` with argv[0] the
// subcommand name; it parses its own options (CLI11, so `--help` explains every one), calls the
// library and returns an exit code. They live in this library so tests can call them directly.

#include <functional>
#include <string>
#include <vector>

namespace gigapose {

struct Command {
  std::string name;
  std::string summary;
  std::function<int(int, char**)> run;
};

// The table of all subcommands, in the order `gigapose --help` lists them.
const std::vector<Command>& Commands();

// Runs `gigapose <argv...>`: dispatches to a subcommand, prints help, catches gigapose::Error and
// std::exception (message to stderr, exit code 1). Used by main() and by CLI tests.
int RunGigaPose(int argc, char** argv);

}  // namespace gigapose
