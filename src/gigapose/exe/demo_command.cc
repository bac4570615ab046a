// gigapose demo: the README's main job on the embedded default. Onboards the shipped example object with the
// shipped model, estimates its pose in the real LM-O image (GT mask as the detection) and in a synthetic scene
// rendered by the project, prints poses, errors against GT and per-stage times, and writes the pictures.

#include <cstdio>
#include <random>
#include <string>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <nlohmann/json.hpp>

#include "gigapose/exe/cli_io.h"
#include "gigapose/exe/model_defaults.h"
#include "gigapose/visualization/line_plot.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/pose_refiner.h"
#include "gigapose/pipeline/report_json.h"
#include "gigapose/render/synthetic_scene.h"
#include "gigapose/visualization/visualization.h"
#include "gigapose/render/renderer.h"
#include "gigapose/render/template_renderer.h"
#include "gigapose/bop/example_image.h"
#include "gigapose/eval/pose_error.h"
#include "gigapose/image/image_io.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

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

void DrawCase(const cv::Mat& rgb, const cv::Mat& mask, const EstimateReport& report, const TemplateBank& bank,
              const TriangleMesh& mesh, const CameraIntrinsics& camera, const Rigid3d& gt, const std::string& path) {
  RendererOptions render_options;
  render_options.width = rgb.cols;
  render_options.height = rgb.rows;
  auto renderer = Renderer::Create(render_options);
  renderer->AddMesh(0, mesh);
  VisualizationInputs vis;
  vis.rgb = rgb;
  vis.detection_mask = mask;
  if (!report.hypotheses.empty()) {
    vis.pose_mask = renderer->Render({{0, report.hypotheses[0].cam_from_obj}}, camera).ForegroundMask();
  }
  vis.gt_mask = renderer->Render({{0, gt}}, camera).ForegroundMask();
  WriteImageRgb(path, DrawEstimate(vis, report, bank));
  std::printf("  picture   %s\n", path.c_str());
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
      report.hypotheses[0].cam_from_obj = best->cam_from_obj;  // drawn below
    }
  }
  const EstimateTimings& t = report.timings;
  std::printf("  times     preprocess %.1f ms, F_ae %.1f ms, retrieval %.1f ms, F_ist + heads %.1f ms, "
              "RANSAC + recovery %.1f ms; total %.1f ms (%d query crop%s)\n",
              t.preprocess_ms, t.ae_ms, t.retrieval_ms, t.ist_ms, t.ransac_ms, t.total_ms, report.query_rotations,
              report.query_rotations == 1 ? "" : "s");
  DrawCase(rgb, mask, report, bank, mesh, camera, gt, vis_path);
  return out;
}

}  // namespace

int RunDemo(int argc, char** argv) {
  CLI::App app{
      "The main job on the embedded default: onboard the shipped example object (examples/lmo_obj5, LM-O object 5) "
      "with the shipped model, estimate its 6D pose in the real LM-O test image and in a synthetic scene, print the "
      "poses, their errors against GT (MSSD, MSPD, rotation, translation) and the per-stage times, and write the "
      "pictures (input + mask, query/template correspondences, aligned template, final pose contour: green = "
      "estimate, yellow = GT) into --out."};
  std::string weights, example_dir, out = "demo_output";
  int threads = 0;
  unsigned seed = 7;
  int level = 1;
  app.add_option("--weights", weights, "weight file (default: " + DefaultWeightsDescription() + ")");
  app.add_option("--example", example_dir, "example folder (default: examples/lmo_obj5 of the repository)");
  app.add_option("--out", out, "output folder")->capture_default_str();
  app.add_option("--seed", seed, "seed of the synthetic scene")->capture_default_str();
  app.add_option("--level", level, "template icosphere level (1 = the reference's 162 views; 0 = 42, for quick checks)")
      ->capture_default_str();
  NetworkOptions network;
  AddPrecisionFlags(&app, &network);
  app.add_option("--threads", threads, "torch threads (0 = all cores)")->capture_default_str();
  RefinementOptions refine;
  refine.iterations = 0;
  app.add_option("--refine", refine.iterations,
                 "also refine each pose by render-and-match with N iterations (not in the reference); 0 = off")
      ->capture_default_str()
      ->check(CLI::Range(0, 20));
  app.add_option("--hypotheses", refine.hypotheses, "top coarse hypotheses refined and verified")
      ->capture_default_str()
      ->check(CLI::Range(1, 10));
  CLI11_PARSE(app, argc, argv);

  if (example_dir.empty()) {
    example_dir = FindInRepository("examples/lmo_obj5");
    GP_CHECK(!example_dir.empty()) << "no examples/lmo_obj5 beside the binary: pass --example DIR";
  }
  CreateDirs(out);
  const ExampleImage example = LoadExampleImage(example_dir);
  PoseEstimatorOptions options;
  options.weights = weights.empty() ? DefaultWeightsPath() : weights;
  options.network.bf16 = network.bf16;
  options.network.force_fp32 = network.force_fp32;
  options.network.num_threads = threads;
  options.onboarding.render.level = level;
  auto estimator = PoseEstimator::Create(options);
  std::printf("model     %s\n          %s\n", options.weights.c_str(), estimator->backend().Description().c_str());

  OnboardingReport onboarding;
  const TemplateBank bank = estimator->Onboard(example.mesh, example.mesh_path, &onboarding);
  std::printf("onboarding %s: %d templates in %.2f s (render + crop %.2f s, F_ae %.2f s, F_ist %.2f s)\n",
              example.mesh_path.c_str(), bank.num_templates, onboarding.total_seconds,
              onboarding.render_seconds + onboarding.crop_seconds, onboarding.ae_seconds, onboarding.ist_seconds);
  std::vector<cv::Mat> crops;  // the bank's template crops (BGR PNG) as RGBA for the contact sheet
  for (size_t i = 0; i < bank.crop_png.size(); ++i) {
    const cv::Mat bgr = cv::imdecode(bank.crop_png[i], cv::IMREAD_COLOR);
    cv::Mat rgba;
    cv::cvtColor(bgr, rgba, cv::COLOR_BGR2RGBA);
    const cv::Mat mask(kCropSize, kCropSize, CV_8U, const_cast<uint8_t*>(bank.Mask(i)));
    cv::Mat alpha = mask > 0;
    cv::insertChannel(alpha, rgba, 3);
    crops.push_back(rgba);
  }
  if (!crops.empty()) WriteContactSheet(JoinPaths(out, "templates.png"), crops);

  std::unique_ptr<PoseRefiner> refiner;
  if (refine.iterations > 0 || refine.hypotheses > 1) {
    refiner = std::make_unique<PoseRefiner>(example.mesh, estimator->backend(), refine);
  }
  nlohmann::json summary;
  summary["model"] = options.weights;
  summary["onboarding_s"] = onboarding.total_seconds;
  summary["cases"].push_back(RunCase("Real image: " + example.name + " (GT visible mask as the detection)", *estimator,
                                     bank, example.mesh, example.diameter_mm, example.rgb, example.mask,
                                     example.camera, example.cam_from_obj, JoinPaths(out, "lmo_estimate.png"),
                                     refiner.get()));

  // A synthetic scene of the same object: random pose, intrinsics and position, shaded, noise background.
  RendererOptions render_options;
  auto renderer = Renderer::Create(render_options);
  renderer->AddMesh(0, example.mesh);
  std::mt19937 rng(seed);
  const SyntheticScene scene = RenderSyntheticScene(*renderer, 0, example.diameter_mm, SyntheticSceneOptions(), rng);
  summary["cases"].push_back(RunCase("Synthetic scene (seed " + std::to_string(seed) + ", rendered by gigapose)",
                                     *estimator, bank, example.mesh, example.diameter_mm, scene.rgb, scene.mask,
                                     scene.camera, scene.cam_from_obj, JoinPaths(out, "synthetic_estimate.png"),
                                     refiner.get()));
  WriteJsonFile(JoinPaths(out, "demo.json"), summary);
  std::printf("\nwrote %s/{lmo_estimate.png, synthetic_estimate.png, templates.png, demo.json}\n", out.c_str());
  return 0;
}

}  // namespace gigapose
