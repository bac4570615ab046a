// gigapose eval-model: the held-out metrics of a trained model (model_eval/model_evaluation.h; docs/MODEL.md).

#include <algorithm>
#include <cstdio>
#include <sstream>
#include <string>

#include <CLI/CLI.hpp>

#include "gigapose/exe/cli_io.h"
#include "gigapose/exe/model_defaults.h"
#include "gigapose/model_eval/model_evaluation.h"
#include "gigapose/pipeline/estimator_options.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

namespace {

void AddSymmetryOptions(CLI::App* app, ModelEvaluationOptions* options, bool* no_detect_symmetries) {
  app->add_flag("--no-detect-symmetries", *no_detect_symmetries,
                "do not find the symmetries of one-colour objects from their geometry when the set's models_info "
                "declares none (T-LESS of ../shared/data: BOP evaluates every T-LESS object as symmetric)");
  app->add_option("--symmetry-tolerance-mm", options->symmetry_detection.tolerance_mm,
                  "symmetry detection: a rotation is a symmetry when the surface moves by less than max(this, "
                  "--symmetry-tolerance-fraction x diameter) (Hausdorff distance)")
      ->capture_default_str();
  app->add_option("--symmetry-tolerance-fraction", options->symmetry_detection.tolerance_diameter_fraction,
                  "symmetry detection: the tolerance's part relative to the diameter")
      ->capture_default_str();
}

// The inference settings of the estimator under evaluation (-1 / 0 = the weight file's recommendation): the
// estimator's registry entries (pipeline/estimator_options.h), each in eval-model's dashed spelling and in the
// registry's, which estimate and bop-infer take (--query-rotations = --query_rotations). `registry` must outlive
// parsing.
void AddEstimatorOptions(CLI::App* app, ModelEvaluationOptions* options, OptionRegistry* registry) {
  RegisterOptions(&options->estimator, registry);
  AddRegistryFlags(app, registry,
                   {"query_rotations", "canonical_", "coarse_improvements", "angle_search", "similarity_bf16",
                    "onboarding.inplane_smoothing_", "ransac.refine_translation", "recovery.correct_off_axis"},
                   /*dashed_aliases=*/true);
  app->add_option("--refine", options->refine.iterations,
                  "render-and-match refinement iterations of every synthetic query (not in the reference; 0 = off)")
      ->capture_default_str();
  app->add_option("--hypotheses", options->refine.hypotheses,
                  "top coarse hypotheses refined and verified per query (the best is scored; 1 = the top one)")
      ->capture_default_str();
}

}  // namespace

int RunEvalModel(int argc, char** argv) {
  CLI::App app{
      "Evaluate a model on held-out objects (the YCB-V and T-LESS models of ../shared/data/models and the LM-O models "
      "of ../shared/data/lmo-mini, never trained on; or any BOP models folder): synthetic queries (random distance, "
      "position and intrinsics, shaded or flat light, random background, occluders) with uniformly random rotations "
      "and with upright-like ones (in-plane angle near the templates', as real test poses), each with the GT mask "
      "and degraded masks (eroded / dilated / cut) at the given IoUs, plus an in-plane sweep (the same views rotated "
      "about the ray) -> top-1 / top-5 retrieval accuracy (< 20 deg, along the ray, symmetry-aware), median in-plane "
      "and scale errors, MSSD / MSPD recall and AR, accuracy by factor; the real LM-O example image; onboarding and "
      "per-detection times. Writes <out>/report.md, report.json, queries.csv, hypotheses.csv, inplane.png and "
      "mask_iou.png."};
  ModelEvaluationOptions options;
  std::string sets = "ycbv,tless,lmo", ious = "0.9,0.7,0.5", distributions = "uniform,upright";
  app.add_option("--weights", options.estimator.weights,
                 "weight file (default: " + DefaultWeightsDescription() + ")");
  app.add_option("--models", options.models_root,
                 "folder with ycbv/<name>/textured.obj and tless/obj_*.stl (default: ../shared/data/models of the repo)");
  app.add_option("--sets", sets,
                 "object sets, comma-separated: ycbv, tless (under --models), lmo (../shared/data/lmo-mini/models) or "
                 "NAME=DIR (a BOP models folder: obj_*.ply in mm + models_info.json)")
      ->capture_default_str();
  app.add_option("--distributions", distributions, "query rotations: uniform, upright (comma-separated)")
      ->capture_default_str();
  app.add_option("--sweep-scenes", options.sweep_scenes_per_object,
                 "scenes per object of the in-plane sweep (each at 0, 22.5, ..., 180 deg; 0 = none)")
      ->capture_default_str();
  OptionRegistry registry;
  AddEstimatorOptions(&app, &options, &registry);
  app.add_option("--max-objects", options.max_objects_per_set, "objects per set (0 = all)")->capture_default_str();
  bool no_detect_symmetries = false;
  AddSymmetryOptions(&app, &options, &no_detect_symmetries);
  app.add_option("--queries", options.queries_per_object, "synthetic queries per object and distribution")
      ->capture_default_str();
  app.add_option("--mask-ious", ious, "degraded-mask IoUs, comma-separated (the GT mask is always run)")
      ->capture_default_str();
  app.add_option("--seed", options.seed, "seed of the scenes and mask degradations")->capture_default_str();
  app.add_option("--example", options.example_dir,
                 "real-image example folder (example.json + image, mask, mesh; default: examples/lmo_obj5); 'none' skips");
  app.add_option("--speed-detections", options.speed_detections, "GT-mask detections timed")->capture_default_str();
  AddPrecisionFlags(&app, &options.estimator.network);
  app.add_option("--threads", options.estimator.network.num_threads, "torch threads (0 = all cores)")
      ->capture_default_str();
  app.add_option("--out", options.out_dir,
                 "output folder (report.md, report.json, queries.csv, hypotheses.csv, inplane.png, mask_iou.png)")
      ->required();
  bool no_progress = false;
  app.add_flag("--no-progress", no_progress, "no progress bar");
  CLI11_PARSE(app, argc, argv);
  options.detect_symmetries = !no_detect_symmetries;

  if (options.estimator.weights.empty()) options.estimator.weights = DefaultWeightsPath();
  if (options.example_dir.empty()) options.example_dir = FindInRepository("examples/lmo_obj5");
  if (options.example_dir == "none") options.example_dir.clear();
  options.progress_bar = !no_progress;
  options.object_sets.clear();
  std::stringstream set_list(sets);
  for (std::string s; std::getline(set_list, s, ',');) {
    if (s == "lmo") {
      const std::string lmo = FindInRepository("../shared/data/lmo-mini/models");
      GP_CHECK(!lmo.empty()) << "--sets lmo: no ../shared/data/lmo-mini/models beside the repository (use NAME=DIR)";
      s = "lmo=" + lmo;
    }
    if (!s.empty()) options.object_sets.push_back(s);
  }
  // Only the named sets (ycbv, tless) live under --models; NAME=DIR sets bring their folder.
  const bool needs_models_root = std::any_of(options.object_sets.begin(), options.object_sets.end(),
                                             [](const std::string& s) { return s.find('=') == std::string::npos; });
  if (options.models_root.empty() && needs_models_root) {
    options.models_root = FindInRepository("../shared/data/models");
    GP_CHECK(!options.models_root.empty()) << "no ../shared/data/models beside the repository: pass --models DIR";
  }
  options.distributions.clear();
  std::stringstream distribution_list(distributions);
  for (std::string s; std::getline(distribution_list, s, ',');) {
    if (!s.empty()) options.distributions.push_back(s);
  }
  options.mask_ious.clear();
  std::stringstream iou_list(ious);
  for (std::string s; std::getline(iou_list, s, ',');) {
    if (s.empty()) continue;
    try {
      options.mask_ious.push_back(std::stod(s));
    } catch (const std::exception&) {
      GP_THROW() << "--mask-ious: '" << s << "' is not a number";
    }
  }
  const ModelEvaluationReport report = EvaluateModel(options);
  std::printf("%s\n", report.Markdown().c_str());
  std::printf("wrote %s/{report.md, report.json, queries.csv, hypotheses.csv, inplane.png, mask_iou.png}\n",
              options.out_dir.c_str());
  return 0;
}

}  // namespace gigapose
