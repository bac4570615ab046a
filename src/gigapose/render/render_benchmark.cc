// Benchmarks of the renderer: 162 templates (640x480, RGBA + depth readback) of a mesh, and one view with the
// default request (arg 0) and the template path (arg 1); CPU time is the process's (llvmpipe threads included).
//   build-*/src/gigapose/render/render_benchmark [--mesh PATH --units mm|m] [google-benchmark flags]
// Without --mesh it uses $GIGAPOSE_SHARED_DIR (default ../shared)/data/lmo-mini/models/obj_000005.ply and the YCB-V cracker box OBJ.

#include <benchmark/benchmark.h>

#include <cmath>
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

// A UV sphere of radius 100 mm (diameter close to the LM-O example's 201 mm) with 2 x rings x segments
// triangles and vertex colours: the calibration mesh of ../shared/docs/platform.md (~50k triangles).
TriangleMesh UvSphere(int rings, int segments) {
  TriangleMesh mesh;
  for (int r = 0; r <= rings; ++r) {
    const double theta = M_PI * r / rings;
    for (int s = 0; s <= segments; ++s) {
      const double phi = 2 * M_PI * s / segments;
      const Eigen::Vector3f n(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
      mesh.vertices.push_back(100.0f * n);
      mesh.normals.push_back(n);
      mesh.colors.push_back(0.5f * (n + Eigen::Vector3f::Ones()));
    }
  }
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const int a = r * (segments + 1) + s, b = a + segments + 1;
      mesh.faces.push_back(Eigen::Vector3i(a, b, a + 1));
      mesh.faces.push_back(Eigen::Vector3i(a + 1, b, b + 1));
    }
  return mesh;
}

void RegisterMesh(const std::string& name, const TriangleMesh& mesh) {
  const std::string label = name + " (" + std::to_string(mesh.faces.size()) + " triangles)";
  // Full RenderTemplates: context creation + upload + 162 renders with RGBA + depth readback.
  benchmark::RegisterBenchmark(("RenderTemplates162/" + name).c_str(), [mesh, label](benchmark::State& state) {
    for (auto _ : state) {
      TemplateSet set = RenderTemplates(mesh);
      benchmark::DoNotOptimize(set.views.data());
    }
    state.SetLabel(label);
  })->Unit(benchmark::kMillisecond)->Iterations(2)->MeasureProcessCPUTime();
  // One render call (steady state, context and mesh already there).
  benchmark::RegisterBenchmark(("RenderOneView/" + name).c_str(), [mesh, label](benchmark::State& state) {
    RendererOptions options;
    options.lean_shaders = state.range(0) == 1;
    auto renderer = Renderer::Create(options);
    renderer->AddMesh(0, mesh);
    const std::vector<Rigid3d> poses = TemplatePoses(1, 400.0);
    RenderRequest request;
    request.instance_masks = false;
    if (state.range(0) == 1) {  // the template path: lean shader, RGBA + depth only
      request.instance_ids = false;
      request.rgb = false;
      request.rgba = true;
    }
    size_t i = 0;
    for (auto _ : state) {
      RenderResult r = renderer->Render({{0, poses[i++ % poses.size()]}}, TemplateCamera(), request);
      benchmark::DoNotOptimize(r.rgb.data);
    }
    state.SetLabel(label + (state.range(0) == 1 ? ", lean, rgba + depth" : ", rgb + depth + ids"));
  })->Unit(benchmark::kMillisecond)->Arg(0)->Arg(1)->MeasureProcessCPUTime();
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
    MeshLoadOptions load;
    load.units = ParseMeshUnits(units);
    RegisterMesh("custom", LoadMesh(mesh_path, load));
    RegisterMesh("uv_sphere_50k", UvSphere(158, 158));
  } else {
    const char* env = std::getenv("GIGAPOSE_SHARED_DIR");
    const std::string shared = env ? env : GIGAPOSE_DEFAULT_SHARED_DIR;
    MeshLoadOptions mm, m;
    mm.units = MeshUnits::kMillimetres;
    m.units = MeshUnits::kMetres;
    RegisterMesh("lmo_obj5", LoadMesh(JoinPaths(shared, "data/lmo-mini/models/obj_000005.ply"), mm));
    RegisterMesh("ycbv_cracker_box", LoadMesh(JoinPaths(shared, "data/models/ycbv/003_cracker_box/textured.obj"), m));
    RegisterMesh("uv_sphere_50k", UvSphere(158, 158));
  }
  int rest_argc = static_cast<int>(rest.size());
  benchmark::Initialize(&rest_argc, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
