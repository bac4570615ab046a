// Shared main() for the Google Benchmark programs: applies the runtime environment (OMP_WAIT_POLICY) first.
#include <benchmark/benchmark.h>

#include "gigapose/util/runtime_env.h"

int main(int argc, char** argv) {
  gigapose::EnsureRuntimeEnvironment(argc, argv);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
