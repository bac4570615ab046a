// gigapose onboard: render the templates of a mesh, encode them with F_ae / F_ist, write a template bank.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "gigapose/exe/cli_io.h"
#include "gigapose/exe/model_defaults.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

int RunOnboard(int argc, char** argv) {
  CLI::App app{
      "Onboard a novel object: render its 162 GigaPose templates (icosphere level 1, 400 mm, K_T, flat light), "
      "crop them to 224 (M_T), extract F_ae and F_ist features and write a template bank file. Run once per "
      "object; `gigapose estimate` then reads the bank.",
      "gigapose onboard"};
  std::string mesh_path, out_path, units = "auto", weights, device = "cpu";
  int level = 1;
  bool fp32 = false, no_progress = false;
  app.add_option("--mesh", mesh_path, "CAD mesh of the object (PLY, OBJ+MTL, STL, ...), in mm")->required();
  app.add_option("--out", out_path, "template bank file to write (e.g. obj.bank)")->required();
  app.add_option("--units", units, "units of the mesh file: auto (= mm, warns if implausible), mm, cm, m")
      ->capture_default_str();
  app.add_option("--weights", weights, "network weight file (default: " + DefaultWeightsDescription() + ")");
  app.add_option("--level", level, "template icosphere level: 0 (42 views), 1 (162, the reference), 2 (642)")
      ->capture_default_str();
  app.add_option("--device", device, "cpu or cuda")->capture_default_str();
  NetworkOptions network;
  AddPrecisionFlags(&app, &network);
  app.add_flag("--fp32", fp32, "store features as float32 (default float16: half the size)");
  app.add_flag("--no-progress", no_progress, "no progress bars");
  bool sequential = false;
  app.add_flag("--sequential", sequential,
               "render and encode the templates in turn on one thread instead of rendering the next batch while "
               "the networks encode this one (the same bank; for comparison)");
  CLI11_PARSE(app, argc, argv);

  PoseEstimatorOptions options;
  options.weights = weights.empty() ? DefaultWeightsPath() : weights;
  options.network.device = device;
  options.network.bf16 = network.bf16;
  options.network.force_fp32 = network.force_fp32;
  options.network.channels_last = network.channels_last;
  options.network.dnnl_linear = network.dnnl_linear;
  options.onboarding.render.level = level;
  options.onboarding.show_progress = !no_progress;
  options.onboarding.overlap_rendering = !sequential;
  MeshLoadOptions load;
  load.units = ParseMeshUnits(units);
  const TriangleMesh mesh = LoadMesh(mesh_path, load);
  auto estimator = PoseEstimator::Create(options);
  OnboardingReport report;
  // Not estimator->Onboard: the angle search's index is not stored in the bank file (a detection builds it).
  TemplateBank bank = OnboardObject(mesh, mesh_path, estimator->backend(), estimator->options().onboarding, &report);
  bank.mesh_units = units;
  bank.Save(out_path, /*half_features=*/!fp32);
  std::printf("{\"bank\": \"%s\", \"templates\": %d, \"diameter_mm\": %.3f, \"features\": \"%s\", "
              "\"seconds\": {\"render\": %.2f, \"crop\": %.2f, \"f_ae\": %.2f, \"f_ist\": %.2f, \"total\": %.2f}}\n",
              out_path.c_str(), bank.num_templates, bank.diameter_mm, bank.features_id.c_str(), report.render_seconds,
              report.crop_seconds, report.ae_seconds, report.ist_seconds, report.total_seconds);
  return 0;
}

}  // namespace gigapose
