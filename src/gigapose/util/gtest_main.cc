// Shared main() for every test binary: applies the runtime environment (OMP_WAIT_POLICY) first.
#include <gtest/gtest.h>

#include "gigapose/util/runtime_env.h"

int main(int argc, char** argv) {
  gigapose::EnsureRuntimeEnvironment(argc, argv);
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
