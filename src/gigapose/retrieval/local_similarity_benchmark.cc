// Similarity search per detection (162 templates, 16x16 patches), fast (gathered valid patches, one GEMM)
// vs naive dense. Run: build-est/src/gigapose/retrieval/local_similarity_benchmark
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>

#include "gigapose/retrieval/local_similarity.h"

namespace gigapose {
namespace {

constexpr int kN = 162, kP = 256;

// Ellipse masks with ~50 % of the patches valid (random centre jitter and aspect).
std::vector<uint8_t> EllipseMask(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  const double cx = 7.5 + u(rng), cy = 7.5 + u(rng), a = 7.0 + 0.8 * u(rng), b = 40.7 / a;
  std::vector<uint8_t> m(kP);
  for (int i = 0; i < kP; ++i) {
    const double dx = (i % 16 - cx) / a, dy = (i / 16 - cy) / b;
    m[i] = dx * dx + dy * dy <= 1.0;
  }
  return m;
}

struct Data {
  int D;
  std::vector<float> templates, queries;
  std::vector<uint8_t> tmasks;
  std::vector<std::vector<uint8_t>> qmasks;
  double fill = 0;
};

const Data& GetData(int D) {
  static std::map<int, Data> cache;
  auto it = cache.find(D);
  if (it != cache.end()) return it->second;
  Data d{D, {}, {}, {}, {}};
  std::mt19937 rng(D);
  std::normal_distribution<float> g(0, 1);
  d.queries.resize(4 * static_cast<size_t>(D) * kP);
  for (float& v : d.queries) v = g(rng);
  d.templates.resize(static_cast<size_t>(kN) * D * kP);
  for (size_t i = 0; i < d.templates.size(); ++i) d.templates[i] = d.queries[i % (static_cast<size_t>(D) * kP)] + g(rng);
  size_t valid = 0;
  for (int n = 0; n < kN; ++n) {
    const auto m = EllipseMask(rng);
    d.tmasks.insert(d.tmasks.end(), m.begin(), m.end());
  }
  for (int b = 0; b < 4; ++b) d.qmasks.push_back(EllipseMask(rng));
  for (uint8_t m : d.tmasks) valid += m;
  d.fill = static_cast<double>(valid) / d.tmasks.size();
  return cache.emplace(D, std::move(d)).first->second;
}

void BM_SearchFast(benchmark::State& state) {
  const Data& d = GetData(static_cast<int>(state.range(0)));
  const TemplateIndex bank(FeatureMapsView{d.templates.data(), kN, d.D, 16}, d.tmasks);
  for (auto _ : state) {
    auto r = bank.Search(FeatureMapsView{d.queries.data(), 1, d.D, 16}, d.qmasks[0]);
    benchmark::DoNotOptimize(r.candidates.data());
  }
  const double rows = std::count(d.qmasks[0].begin(), d.qmasks[0].end(), 1);
  state.counters["template_fill"] = d.fill;
  state.counters["query_fill"] = rows / kP;
  // GEMM work of the fast path (dense: 2 * 162 * 256 * 256 * D).
  state.counters["GFLOP"] = 2.0 * rows * static_cast<double>(bank.total_valid()) * d.D * 1e-9;
}

// The same search with LocalSimilarityOptions::bf16 (range(1) = 1) or fp32 (0), D = range(0), batch range(2).
void BM_SearchPrecision(benchmark::State& state) {
  const Data& d = GetData(static_cast<int>(state.range(0)));
  LocalSimilarityOptions options;
  options.bf16 = state.range(1) != 0;
  const TemplateIndex bank(FeatureMapsView{d.templates.data(), kN, d.D, 16}, d.tmasks, options);
  const int batch = static_cast<int>(state.range(2));
  const std::vector<std::vector<uint8_t>> masks(d.qmasks.begin(), d.qmasks.begin() + batch);
  for (auto _ : state) {
    auto r = bank.SearchBatch(FeatureMapsView{d.queries.data(), batch, d.D, 16}, masks);
    benchmark::DoNotOptimize(r.data());
  }
  state.SetItemsProcessed(batch * state.iterations());  // items = query crops
}

void BM_SearchFastBatch4(benchmark::State& state) {
  const Data& d = GetData(static_cast<int>(state.range(0)));
  const TemplateIndex bank(FeatureMapsView{d.templates.data(), kN, d.D, 16}, d.tmasks);
  for (auto _ : state) {
    auto r = bank.SearchBatch(FeatureMapsView{d.queries.data(), 4, d.D, 16}, d.qmasks);
    benchmark::DoNotOptimize(r.data());
  }
  state.SetItemsProcessed(4 * state.iterations());  // items = detections
}

void BM_SearchNaive(benchmark::State& state) {
  const Data& d = GetData(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    auto r = LocalSimilarityNaive(FeatureMapsView{d.templates.data(), kN, d.D, 16}, d.tmasks,
                                  FeatureMapsView{d.queries.data(), 1, d.D, 16}, d.qmasks[0]);
    benchmark::DoNotOptimize(r.candidates.data());
  }
}

void BM_BuildBank(benchmark::State& state) {
  const Data& d = GetData(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    TemplateIndex bank(FeatureMapsView{d.templates.data(), kN, d.D, 16}, d.tmasks);
    benchmark::DoNotOptimize(&bank);
  }
}

// The machine is shared: with --benchmark_repetitions=N the "min" aggregate is the least disturbed run.
double Min(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

BENCHMARK(BM_SearchFast)->Arg(1024)->Arg(384)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", Min);
BENCHMARK(BM_SearchPrecision)->ArgsProduct({{192}, {0, 1}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", Min);
BENCHMARK(BM_SearchFastBatch4)->Arg(1024)->Arg(384)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", Min);
BENCHMARK(BM_SearchNaive)->Arg(1024)->Arg(384)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", Min);
BENCHMARK(BM_BuildBank)->Arg(1024)->Unit(benchmark::kMillisecond)->UseRealTime()->ComputeStatistics("min", Min);

}  // namespace
}  // namespace gigapose

// main(): util/benchmark_main.cc (applies the runtime environment first).
