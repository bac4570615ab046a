// Evaluator speed on 1000 estimates: the GT poses of lmo-mini (scene 2 image 3, 8 objects) perturbed
// (rotation up to ~5 deg, translation up to ~10 mm), 125 per object, with targets of inst_count 125 so
// that every estimate is evaluated. MSSD+MSPD and VSD (project renderer, llvmpipe on CPU) are timed
// separately. Run: build-<name>/src/gigapose/eval/bop19_evaluator_benchmark
#include <memory>
#include <random>

#include <benchmark/benchmark.h>

#include "gigapose/eval/bop19_evaluator.h"
#include "gigapose/geometry/rotation.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/render/depth_render_function.h"
#include "gigapose/util/file.h"
#include <cstdlib>
#include <filesystem>

namespace gigapose {
namespace {

// ../shared beside the repository (or GIGAPOSE_SHARED_DIR).
std::string SharedDir() {
  if (const char* env = std::getenv("GIGAPOSE_SHARED_DIR")) return env;
  return (std::filesystem::path(__FILE__).parent_path() / "../../../../shared").lexically_normal().string();
}

struct Setup {
  Setup() : dataset(JoinPaths(SharedDir(), "data/lmo-mini")) {
    infos = dataset.ModelsInfo(true);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
    for (const BopGtInstance& gt : dataset.ImageGt(2, 3)) {
      targets.push_back(BopTarget{2, 3, gt.obj_id, 125});
      MeshLoadOptions o;
      o.units = MeshUnits::kMillimetres;
      meshes[gt.obj_id] = LoadMesh(dataset.ModelPath(gt.obj_id, true), o);
      for (int i = 0; i < 125; ++i) {
        BopEstimate e;
        e.scene_id = 2;
        e.im_id = 3;
        e.obj_id = gt.obj_id;
        e.score = 0.5 + 0.5 * u(rng);
        e.R = AxisAngleToRotation(Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.05) * gt.R;
        e.t = gt.t + Eigen::Vector3d(u(rng), u(rng), u(rng)) * 10.0;
        e.time = 1.0;
        estimates.push_back(e);
      }
    }
  }
  ModelPointsProvider Points() {
    return [this](int obj_id) {
      const TriangleMesh& mesh = meshes.at(obj_id);
      return VerticesAsMatrix(mesh);
    };
  }
  DepthRenderer Depth() {
    return MakeDepthRenderFunction([this](int obj_id) -> const TriangleMesh& { return meshes.at(obj_id); });
  }
  BopDataset dataset;
  std::map<int, ModelInfo> infos;
  std::vector<BopTarget> targets;
  std::vector<BopEstimate> estimates;
  std::map<int, TriangleMesh> meshes;
};

Setup& GetSetup() {
  static Setup setup;
  return setup;
}

void Run(benchmark::State& state, std::vector<BopErrorType> types) {
  Setup& s = GetSetup();
  Bop19Options options;
  options.error_types = types;
  double ar = 0;
  for (auto _ : state) {
    const Bop19Report report = EvaluateBop19(s.dataset, s.targets, s.estimates, s.infos, s.Points(), s.Depth(), options);
    ar = report.ar;
    state.counters["evaluated"] = report.rows_evaluated;
  }
  state.counters["AR"] = ar;
  state.counters["estimates_per_s"] =
      benchmark::Counter(static_cast<double>(s.estimates.size()), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_Bop19MssdMspd(benchmark::State& state) { Run(state, {BopErrorType::kMssd, BopErrorType::kMspd}); }
void BM_Bop19Vsd(benchmark::State& state) { Run(state, {BopErrorType::kVsd}); }
BENCHMARK(BM_Bop19MssdMspd)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_Bop19Vsd)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace
}  // namespace gigapose

// main(): util/benchmark_main.cc (applies the runtime environment first).
