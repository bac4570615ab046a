// Per-detection time of PoseEstimator::Estimate with the shipped model and the file's recommendations, with the
// networks' inter-op workers (NetworkOptions::inter_op, the default), without them (every forward over all
// threads), and with the angle search's other scoring (PoseEstimatorOptions::angle_search_scoring). Queries: the
// real LM-O example image and 5 synthetic scenes of the example object (GT masks), onboarded once per setting (162
// templates, outside the timing). Each iteration estimates all 6 (items = detections); the stage counters are per
// detection.
//   build/src/gigapose/pipeline/pose_estimator_benchmark [--weights FILE] [google-benchmark flags]
// Alternate the settings within one run (the VM's speed drifts by minutes):
//   --benchmark_repetitions=6 --benchmark_enable_random_interleaving=true

#include <benchmark/benchmark.h>

#include <cstring>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "gigapose/bop/example_image.h"
#include "gigapose/pipeline/example_queries_testing.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/util/file.h"
#include "gigapose/util/runtime_env.h"

namespace gigapose {
namespace {

struct Setup {
  std::unique_ptr<PoseEstimator> estimator;
  TemplateBank bank;
};

void Register(const std::string& weights, const std::shared_ptr<const ExampleImage>& example) {
  const auto queries = std::make_shared<const std::vector<testing::ExampleQuery>>(testing::ExampleQueries(*example, 5));
  struct Setting {
    std::string name;
    bool inter_op;
    std::string angle_search_scoring;
  };
  const std::string other_scoring = PoseEstimatorOptions().angle_search_scoring == "cell" ? "patch" : "cell";
  for (const Setting& setting : {Setting{"inter_op", true, ""}, Setting{"one_forward_at_a_time", false, ""},
                                 Setting{"angle_search_" + other_scoring, true, other_scoring}}) {
    const std::string name = "Estimate/" + setting.name;
    benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& state) {
      static std::map<std::string, Setup> setups;  // onboarded once per setting, kept across repetitions
      Setup& setup = setups[setting.name];
      if (!setup.estimator) {
        PoseEstimatorOptions options;
        options.weights = weights;
        options.network.inter_op = setting.inter_op;
        if (!setting.angle_search_scoring.empty()) options.angle_search_scoring = setting.angle_search_scoring;
        options.onboarding.show_progress = false;
        setup.estimator = PoseEstimator::Create(options);
        setup.bank = setup.estimator->Onboard(example->mesh, example->mesh_path);
        for (const testing::ExampleQuery& q : *queries) setup.estimator->Estimate(q.rgb, q.detection, q.camera, setup.bank);  // warm-up
      }
      EstimateTimings sum;
      for (auto _ : state) {
        for (const testing::ExampleQuery& q : *queries) {
          const EstimateReport report = setup.estimator->Estimate(q.rgb, q.detection, q.camera, setup.bank);
          benchmark::DoNotOptimize(report.hypotheses.data());
          sum.preprocess_ms += report.timings.preprocess_ms;
          sum.ae_ms += report.timings.ae_ms;
          sum.retrieval_ms += report.timings.retrieval_ms;
          sum.ist_ms += report.timings.ist_ms;
        }
      }
      const double n = static_cast<double>(state.iterations() * queries->size());
      state.counters["preprocess_ms"] = sum.preprocess_ms / n;
      state.counters["ae_ms"] = sum.ae_ms / n;
      state.counters["retrieval_ms"] = sum.retrieval_ms / n;
      state.counters["ist_ms"] = sum.ist_ms / n;
      state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(queries->size()));  // detections
    })->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);
  }
}

}  // namespace
}  // namespace gigapose

int main(int argc, char** argv) {
  using namespace gigapose;
  EnsureRuntimeEnvironment(argc, argv);
  std::string weights = JoinPaths(GIGAPOSE_SOURCE_DIR_PATH, "models/gigapose-lite.gpw");
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--weights") == 0 && i + 1 < argc) {
      weights = argv[++i];
    } else {
      rest.push_back(argv[i]);
    }
  }
  auto example = std::make_shared<const ExampleImage>(
      LoadExampleImage(JoinPaths(GIGAPOSE_SOURCE_DIR_PATH, "examples/lmo_obj5")));
  Register(weights, example);
  int rest_argc = static_cast<int>(rest.size());
  benchmark::Initialize(&rest_argc, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
