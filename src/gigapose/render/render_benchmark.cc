// Benchmarks of the renderer: 162 templates (640x480, RGBA + depth readback) of a mesh.
//   build-*/src/gigapose/render/render_benchmark [--mesh PATH --units mm|m] [google-benchmark flags]
// Without --mesh it uses $GIGAPOSE_SHARED_DIR (default ../shared)/data/lmo-mini/models/obj_000005.ply and the YCB-V cracker box OBJ.

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "gigapose/geometry/template_poses.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/util/runtime_env.h"
#include "gigapose/render/renderer.h"
#include "gigapose/render/template_renderer.h"
#include "gigapose/util/file.h"

namespace gigapose {
namespace {

void RegisterMesh(const std::string& name, const std::string& path, MeshUnits units) {
  MeshLoadOptions load;
  load.units = units;
  const TriangleMesh mesh = LoadMesh(path, load);
  const std::string label = name + " (" + std::to_string(mesh.faces.size()) + " triangles)";
  // Full RenderTemplates: context creation + upload + 162 renders with RGBA + depth readback.
  benchmark::RegisterBenchmark(("RenderTemplates162/" + name).c_str(), [mesh, label](benchmark::State& state) {
    for (auto _ : state) {
      TemplateSet set = RenderTemplates(mesh);
      benchmark::DoNotOptimize(set.views.data());
    }
    state.SetLabel(label);
  })->Unit(benchmark::kMillisecond)->Iterations(2);
  // One render call (steady state, context and mesh already there).
  benchmark::RegisterBenchmark(("RenderOneView/" + name).c_str(), [mesh, label](benchmark::State& state) {
    auto renderer = Renderer::Create();
    renderer->AddMesh(0, mesh);
    const std::vector<Rigid3d> poses = TemplatePoses(1, 400.0);
    RenderRequest request;
    request.instance_masks = false;
    size_t i = 0;
    for (auto _ : state) {
      RenderResult r = renderer->Render({{0, poses[i++ % poses.size()]}}, TemplateCamera(), request);
      benchmark::DoNotOptimize(r.rgb.data);
    }
    state.SetLabel(label + ", " + renderer->context().gl_renderer());
  })->Unit(benchmark::kMillisecond);
}

}  // namespace
}  // namespace gigapose

int main(int argc, char** argv) {
  using namespace gigapose;
  EnsureRuntimeEnvironment(argc, argv);
  std::string mesh_path, units = "mm";
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--mesh") == 0 && i + 1 < argc) {
      mesh_path = argv[++i];
    } else if (std::strcmp(argv[i], "--units") == 0 && i + 1 < argc) {
      units = argv[++i];
    } else {
      rest.push_back(argv[i]);
    }
  }
  if (!mesh_path.empty()) {
    RegisterMesh("custom", mesh_path, ParseMeshUnits(units));
  } else {
    const char* env = std::getenv("GIGAPOSE_SHARED_DIR");
    const std::string shared = env ? env : GIGAPOSE_DEFAULT_SHARED_DIR;
    RegisterMesh("lmo_obj5", JoinPaths(shared, "data/lmo-mini/models/obj_000005.ply"), MeshUnits::kMillimetres);
    RegisterMesh("ycbv_cracker_box", JoinPaths(shared, "data/models/ycbv/003_cracker_box/textured.obj"),
                 MeshUnits::kMetres);
  }
  int rest_argc = static_cast<int>(rest.size());
  benchmark::Initialize(&rest_argc, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
