// The one `gigapose` binary: applies the runtime environment, then dispatches to a subcommand.
#include "gigapose/exe/commands.h"
#include "gigapose/util/runtime_env.h"

int main(int argc, char** argv) {
  gigapose::EnsureRuntimeEnvironment(argc, argv);
  return gigapose::RunGigaPose(argc, argv);
}
