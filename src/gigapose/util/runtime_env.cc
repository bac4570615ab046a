#include "gigapose/util/runtime_env.h"

#include <malloc.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <initializer_list>

namespace gigapose {

bool ConfigureAllocator() {
  for (const char* name : {"MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_",
                           "GIGAPOSE_DEFAULT_MALLOC"}) {
    if (std::getenv(name) != nullptr) return false;
  }
  constexpr int kMiB = 1 << 20;
  return mallopt(M_MMAP_THRESHOLD, 32 * kMiB) == 1 && mallopt(M_TOP_PAD, 64 * kMiB) == 1 &&
         mallopt(M_TRIM_THRESHOLD, 1024 * kMiB) == 1;
}

void EnsureRuntimeEnvironment(int argc, char** argv) {
  (void)argc;
  ConfigureAllocator();
  if (std::getenv("OMP_WAIT_POLICY") != nullptr) return;
  if (std::getenv("GIGAPOSE_REEXECED") != nullptr) return;  // never loop
  setenv("OMP_WAIT_POLICY", "passive", 1);
  setenv("GIGAPOSE_REEXECED", "1", 1);
  execv("/proc/self/exe", argv);
  std::fprintf(stderr, "[gigapose warning] could not re-exec with OMP_WAIT_POLICY=passive (%s); "
                       "set it in the environment for full speed\n", std::strerror(errno));
}

}  // namespace gigapose
