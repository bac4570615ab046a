#include "gigapose/util/runtime_env.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace gigapose {

void EnsureRuntimeEnvironment(int argc, char** argv) {
  (void)argc;
  if (std::getenv("OMP_WAIT_POLICY") != nullptr) return;
  if (std::getenv("GIGAPOSE_REEXECED") != nullptr) return;  // never loop
  setenv("OMP_WAIT_POLICY", "passive", 1);
  setenv("GIGAPOSE_REEXECED", "1", 1);
  execv("/proc/self/exe", argv);
  std::fprintf(stderr, "[gigapose warning] could not re-exec with OMP_WAIT_POLICY=passive (%s); "
                       "set it in the environment for full speed\n", std::strerror(errno));
}

}  // namespace gigapose
