// Onboarding without the networks: the render and crop stages of OnboardObject (162 templates of the LM-O example
// mesh, a zero feature backend), and one template's crop by the full-image path (CropTemplate + the full-image
// object coordinates cropped, as before) and by the crop's source pixels (OnboardObject's path).
//   build/src/gigapose/pipeline/onboarding_benchmark [--mesh PATH] [google-benchmark flags]

#include <benchmark/benchmark.h>

#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "gigapose/geometry/template_poses.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/pipeline/onboarding.h"
#include "gigapose/pipeline/zero_backend_testing.h"
#include "gigapose/util/file.h"
#include "gigapose/util/runtime_env.h"

namespace gigapose {
namespace {

void Register(const TriangleMesh& mesh) {
  benchmark::RegisterBenchmark("OnboardRenderCrop162", [mesh](benchmark::State& state) {
    // Zeros for features: onboarding's render and crop cost on the networks' path (object coordinates at the
    // patch points only).
    testing::ZeroBackend backend(/*needs_xyz=*/false);
    OnboardingOptions options;
    options.show_progress = false;
    double render = 0, crop = 0;
    for (auto _ : state) {
      OnboardingReport report;
      TemplateBank bank = OnboardObject(mesh, "", backend, options, &report);
      benchmark::DoNotOptimize(bank.patch_xyz.data());
      render += report.render_seconds;
      crop += report.crop_seconds;
    }
    state.counters["render_ms"] = 1e3 * render / state.iterations();
    state.counters["crop_ms"] = 1e3 * crop / state.iterations();
  })->Unit(benchmark::kMillisecond)->Iterations(2)->MeasureProcessCPUTime();

  // One view (number 0), rendered once; the two ways of cropping it.
  auto view = std::make_shared<TemplateView>();
  TemplateRenderOptions one_view;
  one_view.level = 0;
  RenderTemplateViews(mesh, one_view, [&](int index, TemplateView&& v) {
    if (index == 0) *view = std::move(v);
  });
  const CameraIntrinsics camera = one_view.camera;
  benchmark::RegisterBenchmark("CropOneView/full_image", [view, camera](benchmark::State& state) {
    for (auto _ : state) {
      const TemplateCrop crop = CropTemplate(view->rgba);
      const cv::Mat xyz = ApplyCropResizePad(ObjectCoordinatesFromDepth(view->depth, camera, view->cam_from_obj),
                                             crop.transform);
      benchmark::DoNotOptimize(xyz.data);
    }
  })->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("CropOneView/source_index", [view, camera](benchmark::State& state) {
    for (auto _ : state) {
      const CropTransform transform = TemplateCropTransform(view->rgba);
      const cv::Mat source = CropSourceIndex(transform, view->rgba.size());
      const cv::Mat rgba = GatherPixels(view->rgba, source);
      const cv::Mat xyz = CroppedObjectCoordinates(view->depth, source, camera, view->cam_from_obj);
      benchmark::DoNotOptimize(rgba.data);
      benchmark::DoNotOptimize(xyz.data);
    }
  })->Unit(benchmark::kMicrosecond);
}

}  // namespace
}  // namespace gigapose

int main(int argc, char** argv) {
  using namespace gigapose;
  EnsureRuntimeEnvironment(argc, argv);
  std::string mesh_path = JoinPaths(GIGAPOSE_SOURCE_DIR_PATH, "examples/lmo_obj5/obj_000005.ply");
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--mesh") == 0 && i + 1 < argc) {
      mesh_path = argv[++i];
    } else {
      rest.push_back(argv[i]);
    }
  }
  MeshLoadOptions load;
  load.units = MeshUnits::kMillimetres;
  Register(LoadMesh(mesh_path, load));
  int rest_argc = static_cast<int>(rest.size());
  benchmark::Initialize(&rest_argc, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
