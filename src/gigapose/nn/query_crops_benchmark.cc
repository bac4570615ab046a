// The query's F_ae and F_ist on N crops (the in-plane rotated query crops of PoseEstimatorOptions::
// query_rotations) with the shipped model, as one forward pass of N images or N passes of one image
// (NetworkOptions::batch_size). Random CLIP-range inputs: the cost does not depend on the pixels.
//   build/src/gigapose/nn/query_crops_benchmark [--weights FILE] [google-benchmark flags]
// Each row: /crops/batch_size; real time per call of all N crops.

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/util/file.h"
#include "gigapose/util/runtime_env.h"

namespace gigapose {
namespace {

std::vector<float> RandomCrops(int n) {
  std::mt19937 rng(1);
  std::normal_distribution<float> normal(0.f, 1.f);
  std::vector<float> chw(static_cast<size_t>(n) * 3 * kCropSize * kCropSize);
  for (float& v : chw) v = normal(rng);
  return chw;
}

void Register(const std::string& weights, int threads, bool inter_op) {
  for (const char* net : {"ae", "ist"}) {
    for (int crops : {1, 2, 8}) {
      for (int batch : {1, 2, 8}) {
        if (batch > crops) continue;
        const std::string name = std::string("QueryCrops/") + net + "/" + std::to_string(crops) + "/" +
                                 std::to_string(batch);
        benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& state) {
          NetworkOptions options;  // the file's recommendation (bf16 for the shipped model)
          options.batch_size = batch;
          options.num_threads = threads;
          options.inter_op = inter_op;
          const std::unique_ptr<GigaPoseNetworks> networks = GigaPoseNetworks::Load(weights, options);
          const std::vector<float> chw = RandomCrops(crops);
          const bool ae = std::strcmp(net, "ae") == 0;
          for (int warm = 0; warm < 2; ++warm) ae ? networks->AeFeatures(chw.data(), crops) : networks->IstFeatures(chw.data(), crops);
          for (auto _ : state) {
            const Features f = ae ? networks->AeFeatures(chw.data(), crops) : networks->IstFeatures(chw.data(), crops);
            benchmark::DoNotOptimize(f.data.data());
          }
          state.counters["crops_per_s"] = benchmark::Counter(crops, benchmark::Counter::kIsIterationInvariantRate);
        })->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);
      }
    }
  }
}

}  // namespace
}  // namespace gigapose

int main(int argc, char** argv) {
  using namespace gigapose;
  EnsureRuntimeEnvironment(argc, argv);
  std::string weights = JoinPaths(GIGAPOSE_SOURCE_DIR_PATH, "models/gigapose-lite.gpw");
  int threads = 0;
  bool inter_op = true;
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--weights") == 0 && i + 1 < argc) {
      weights = argv[++i];
    } else if (std::strcmp(argv[i], "--threads") == 0 && i + 1 < argc) {
      threads = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--inter-op") == 0 && i + 1 < argc) {
      inter_op = std::atoi(argv[++i]) != 0;
    } else {
      rest.push_back(argv[i]);
    }
  }
  Register(weights, threads, inter_op);
  int rest_argc = static_cast<int>(rest.size());
  benchmark::Initialize(&rest_argc, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
