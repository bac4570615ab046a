// gigapose demo: the README's main job on the embedded default. Onboards the shipped example object with the
// shipped model, estimates its pose in the real LM-O image (GT mask as the detection) and in a synthetic scene
// rendered by the project, prints poses, errors against GT and per-stage times, and writes the pictures.

#include <cstdio>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "gigapose/bop/example_image.h"
#include "gigapose/eval/pose_error.h"
#include "gigapose/exe/cli_io.h"
#include "gigapose/exe/model_defaults.h"
#include "gigapose/image/image_io.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/pose_refiner.h"
#include "gigapose/pipeline/report_json.h"
#include "gigapose/render/synthetic_scene.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/visualization/visualization.h"

namespace gigapose {
namespace {

void PrintPose(const char* label, const Rigid3d& pose) {
  const Eigen::Matrix3d& R = pose.rotation;
  const Eigen::Vector3d& t = pose.translation;
  std::printf("  %-9s R = [%7.4f %7.4f %7.4f; %7.4f %7.4f %7.4f; %7.4f %7.4f %7.4f]  t = [%8.1f %8.1f %8.1f] mm\n",
              label, R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2), t.x(), t.y(),
              t.z());
}

nlohmann::json ErrorsJson(const PoseErrors& e) {
  return {{"mssd_mm", e.mssd_mm}, {"mssd_rel", e.mssd_rel}, {"mspd_px", e.mspd_px},
          {"rotation_deg", e.rotation_error_deg}, {"translation_mm", e.translation_error_mm}};
}

void PrintErrors(const PoseErrors& e, double diameter_mm) {
  std::printf("  errors    MSSD %.1f mm (%.3f x diameter %.0f mm), MSPD %.1f px, rotation %.1f deg, "
              "translation %.1f mm\n",
              e.mssd_mm, e.mssd_rel, diameter_mm, e.mspd_px, e.rotation_error_deg, e.translation_error_mm);
}

// Estimates, prints and draws one case; returns its JSON summary (EstimateJson + "errors", and with `refiner`
// the refined, verified pose (WithRefinement) and its "refined_errors"; the picture shows the final pose).
nlohmann::json RunCase(const std::string& title, PoseEstimator& estimator, const TemplateBank& bank,
                       const TriangleMesh& mesh, double diameter_mm, const cv::Mat& rgb, const cv::Mat& mask,
                       const CameraIntrinsics& camera, const Rigid3d& gt, const std::string& vis_path,
                       PoseRefiner* refiner) {
  Detection detection;
  detection.mask = mask;
  EstimateReport report = estimator.Estimate(rgb, detection, camera, bank);
  std::printf("\n%s\n", title.c_str());
  nlohmann::json out = EstimateJson(report);
  out["case"] = title;
  out["visualization"] = vis_path;
  PrintPose("GT", gt);
  const Eigen::Matrix3Xd points = VerticesAsMatrix(mesh);
  if (!report.success) std::printf("  estimate FAILED: %s\n", report.failure_reason.c_str());
  if (report.success) {
    const PoseHypothesis& top = report.hypotheses[0];
    PrintPose("estimate", top.cam_from_obj);
    const PoseErrors e = ComputePoseErrors(top.cam_from_obj, gt, points, diameter_mm, camera);
    PrintErrors(e, diameter_mm);
    std::printf("  score     %.3f (%d RANSAC inliers of %d correspondences, template %d, query crop %.0f deg)\n",
                top.score, top.num_inliers, top.num_correspondences, top.template_id, top.query_rotation_deg);
    out["errors"] = ErrorsJson(e);
  }
  if (refiner && !report.hypotheses.empty()) {
    const MultiHypothesisReport refined = refiner->RefineHypotheses(report, mask, camera);
    if (const RefinedHypothesis* best = refined.Best()) {
      out = WithRefinement(out, report, refined);
      PrintPose("refined", best->cam_from_obj);
      const PoseErrors r = ComputePoseErrors(best->cam_from_obj, gt, points, diameter_mm, camera);
      PrintErrors(r, diameter_mm);
      std::printf("  verified  score %.3f (hypothesis %d of %zu; %.0f ms)\n", best->verification.score,
                  best->hypothesis, refined.candidates.size(), refined.total_ms);
      out["refined_errors"] = ErrorsJson(r);
      AdoptBestRefinement(refined, &report);  // drawn below
    }
  }
  const EstimateTimings& t = report.timings;
  std::printf("  times     preprocess %.1f ms, F_ae %.1f ms, retrieval %.1f ms, F_ist + heads %.1f ms, "
              "RANSAC + recovery %.1f ms; total %.1f ms (%d query crop%s)\n",
              t.preprocess_ms, t.ae_ms, t.retrieval_ms, t.ist_ms, t.ransac_ms, t.total_ms, report.query_rotations,
              report.query_rotations == 1 ? "" : "s");
  WriteImageRgb(vis_path, DrawEstimateWithMesh(rgb, mask, report, bank, &mesh, camera, &gt));
  std::printf("  picture   %s\n", vis_path.c_str());
  return out;
}

struct DemoArgs {
  std::string weights, example_dir, out = "demo_output";
  int threads = 0;
  unsigned seed = 7;
  int level = 1;
  NetworkOptions network;
  RefinementOptions refine;
};

void AddDemoFlags(CLI::App* app, DemoArgs* args) {
  app->add_option("--weights", args->weights, "weight file (default: " + DefaultWeightsDescription() + ")");
  app->add_option("--example", args->example_dir, "example folder (default: examples/lmo_obj5 of the repository)");
  app->add_option("--out", args->out, "output folder")->capture_default_str();
  app->add_option("--seed", args->seed, "seed of the synthetic scene")->capture_default_str();
  app->add_option("--level", args->level,
                  "template icosphere level (1 = the reference's 162 views; 0 = 42, for quick checks)")
      ->capture_default_str();
  AddPrecisionFlags(app, &args->network);
  app->add_option("--threads", args->threads, "torch threads (0 = all cores)")->capture_default_str();
  args->refine.iterations = 0;
  app->add_option("--refine", args->refine.iterations,
                  "also refine each pose by render-and-match with N iterations (not in the reference); 0 = off")
      ->capture_default_str()
      ->check(CLI::Range(0, 20));
  app->add_option("--hypotheses", args->refine.hypotheses, "top coarse hypotheses refined and verified")
      ->capture_default_str()
      ->check(CLI::Range(1, 10));
}

// The estimator of the demo (the shipped model unless --weights), its description printed.
std::unique_ptr<PoseEstimator> CreateDemoEstimator(const DemoArgs& args) {
  PoseEstimatorOptions options;
  options.weights = args.weights.empty() ? DefaultWeightsPath() : args.weights;
  options.network.bf16 = args.network.bf16;
  options.network.force_fp32 = args.network.force_fp32;
  options.network.channels_last = args.network.channels_last;
  options.network.dnnl_linear = args.network.dnnl_linear;
  options.network.num_threads = args.threads;
  options.onboarding.render.level = args.level;
  auto estimator = PoseEstimator::Create(options);
  std::printf("model     %s\n          %s\n", options.weights.c_str(), estimator->backend().Description().c_str());
  return estimator;
}

// Onboards the example's object, prints the stage times and writes the templates' contact sheet into `out`.
TemplateBank OnboardExample(PoseEstimator& estimator, const ExampleImage& example, const std::string& out,
                            double* seconds) {
  OnboardingReport onboarding;
  TemplateBank bank = estimator.Onboard(example.mesh, example.mesh_path, &onboarding);
  char index[64] = "";
  if (onboarding.search_index_seconds > 0) {
    std::snprintf(index, sizeof(index), ", angle-search index %.2f s", onboarding.search_index_seconds);
  }
  std::printf("onboarding %s: %d templates in %.2f s (render + crop %.2f s, F_ae %.2f s, F_ist %.2f s%s)\n",
              example.mesh_path.c_str(), bank.num_templates, onboarding.total_seconds,
              onboarding.render_seconds + onboarding.crop_seconds, onboarding.ae_seconds, onboarding.ist_seconds, index);
  WriteTemplateContactSheet(JoinPaths(out, "templates.png"), bank);
  *seconds = onboarding.total_seconds;
  return bank;
}

}  // namespace

int RunDemo(int argc, char** argv) {
  CLI::App app{
      "The main job on the embedded default: onboard the shipped example object (examples/lmo_obj5, LM-O object 5) "
      "with the shipped model, estimate its 6D pose in the real LM-O test image and in a synthetic scene, print the "
      "poses, their errors against GT (MSSD, MSPD, rotation, translation) and the per-stage times, and write the "
      "pictures (input + mask, query/template correspondences, aligned template, final pose contour: green = "
      "estimate, yellow = GT) into --out."};
  DemoArgs args;
  AddDemoFlags(&app, &args);
  CLI11_PARSE(app, argc, argv);

  if (args.example_dir.empty()) {
    args.example_dir = FindInRepository("examples/lmo_obj5");
    GP_CHECK(!args.example_dir.empty()) << "no examples/lmo_obj5 beside the binary: pass --example DIR";
  }
  CreateDirs(args.out);
  const ExampleImage example = LoadExampleImage(args.example_dir);
  auto estimator = CreateDemoEstimator(args);
  nlohmann::json summary;
  summary["model"] = args.weights.empty() ? DefaultWeightsPath() : args.weights;
  double onboarding_s = 0;
  const TemplateBank bank = OnboardExample(*estimator, example, args.out, &onboarding_s);
  summary["onboarding_s"] = onboarding_s;

  std::unique_ptr<PoseRefiner> refiner;
  if (args.refine.iterations > 0 || args.refine.hypotheses > 1) {
    refiner = std::make_unique<PoseRefiner>(example.mesh, estimator->backend(), args.refine);
  }
  summary["cases"].push_back(RunCase("Real image: " + example.name + " (GT visible mask as the detection)", *estimator,
                                     bank, example.mesh, example.diameter_mm, example.rgb, example.mask,
                                     example.camera, example.cam_from_obj, JoinPaths(args.out, "lmo_estimate.png"),
                                     refiner.get()));
  // A synthetic scene of the same object: random pose, intrinsics and position, shaded, noise background.
  const SyntheticScene scene =
      RenderSyntheticScene(example.mesh, example.diameter_mm, SyntheticSceneOptions(), args.seed);
  summary["cases"].push_back(RunCase("Synthetic scene (seed " + std::to_string(args.seed) + ", rendered by gigapose)",
                                     *estimator, bank, example.mesh, example.diameter_mm, scene.rgb, scene.mask,
                                     scene.camera, scene.cam_from_obj, JoinPaths(args.out, "synthetic_estimate.png"),
                                     refiner.get()));
  WriteJsonFile(JoinPaths(args.out, "demo.json"), summary);
  std::printf("\nwrote %s/{lmo_estimate.png, synthetic_estimate.png, templates.png, demo.json}\n", args.out.c_str());
  return 0;
}

}  // namespace gigapose
