// RANSAC + pose recovery per detection (5 candidates, 256 slots each, `valid` correspondences per
// candidate, 25 % outliers). Run: build-est/src/gigapose/estimators/coarse_pose_benchmark
#include <benchmark/benchmark.h>

#include <random>

#include "gigapose/estimators/coarse_pose.h"
#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rotation.h"

namespace gigapose {
namespace {

struct Problem {
  std::vector<CoarseCandidate> candidates;
  TemplateSetGeometry templates;
  Eigen::Matrix3d query_crop, query_K;
};

Problem MakeProblem(int valid) {
  std::mt19937 rng(valid);
  std::uniform_real_distribution<double> u(0, 1);
  std::uniform_int_distribution<int> patch(0, 15), slot(0, 255);
  Problem p;
  p.templates.K = TemplateCamera().K();
  for (int v = 0; v < 162; ++v) {
    p.templates.cam_from_obj.emplace_back(RandomRotation(u(rng), u(rng), u(rng)), Eigen::Vector3d(0, 0, 400));
    Eigen::Matrix3d m;
    const double s = 224.0 / (120 + v % 60);
    m << s, 0, 112 - s * 320, 0, s, 112 - s * 240, 0, 0, 1;
    p.templates.crop_from_image.push_back(m);
  }
  p.query_K << 1066.778, 0, 312.9869, 0, 1067.487, 241.3109, 0, 0, 1;
  p.query_crop << 1.4, 0, 112 - 1.4 * 300, 0, 1.4, 112 - 1.4 * 250, 0, 0, 1;
  for (int k = 0; k < 5; ++k) {
    CoarseCandidate c;
    c.template_id = 10 * k;
    std::vector<bool> used(256, false);
    int n = 0;
    while (n < valid) {
      const int t = slot(rng);
      if (used[t]) continue;
      used[t] = true;
      const int sx = patch(rng), sy = patch(rng);
      const bool outlier = u(rng) < 0.25;
      PatchMatch m;
      m.query = PatchCell::FromIndex(t);
      m.templ = outlier ? PatchCell{sx, sy} : PatchCell{std::clamp(t % 16 - 1, 0, 15), std::clamp(t / 16 + 1, 0, 15)};
      m.scale = static_cast<float>(outlier ? 0.5 + 1.5 * u(rng) : 1.0 + 0.03 * (u(rng) - 0.5));
      m.cos = 0.9f;
      m.sin = static_cast<float>(outlier ? u(rng) : 0.02 * (u(rng) - 0.5));
      c.matches.push_back(m);
      ++n;
    }
    std::sort(c.matches.begin(), c.matches.end(),
              [](const PatchMatch& a, const PatchMatch& b) { return a.query.index() < b.query.index(); });
    p.candidates.push_back(std::move(c));
  }
  return p;
}

void BM_CoarsePose(benchmark::State& state) {
  const Problem p = MakeProblem(static_cast<int>(state.range(0)));
  CoarsePoseOptions options;
  options.ransac.method = static_cast<CorrespondenceMethod>(state.range(1));
  for (auto _ : state) {
    auto r = EstimateCoarsePose(p.candidates, p.templates, p.query_crop, p.query_K, options);
    benchmark::DoNotOptimize(r.hypotheses.data());
  }
}

// Args: valid correspondences per candidate, method (0 = one-correspondence (reference), 1 = two-correspondence).
BENCHMARK(BM_CoarsePose)->Args({60, 0})->Args({128, 0})->Args({256, 0})->Args({60, 1})->Args({128, 1})
    ->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace gigapose

// main(): util/benchmark_main.cc (applies the runtime environment first).
