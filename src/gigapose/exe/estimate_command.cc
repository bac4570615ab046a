// gigapose estimate: the 6D pose of an onboarded object in one RGB image, from one detection.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <optional>
#include <nlohmann/json.hpp>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/exe/cli_io.h"
#include "gigapose/exe/model_defaults.h"
#include "gigapose/image/image_io.h"
#include "gigapose/mesh/triangle_mesh.h"
#include "gigapose/pipeline/estimator_options.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/pose_refiner.h"
#include "gigapose/pipeline/report_json.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/visualization/visualization.h"

namespace gigapose {
namespace {

struct EstimateArgs {
  std::string bank_path, image_path, mask_path, bbox_text, camera_spec, out_path, vis_path, weights, gt_path, mesh_path;
  std::string device = "cpu";
};

// The command's flags, bound to `args`, `options` and `refine` (through `registry`, which must outlive parsing).
void AddEstimateFlags(CLI::App* app, EstimateArgs* args, PoseEstimatorOptions* options, RefinementOptions* refine,
                      OptionRegistry* registry) {
  app->add_option("--bank", args->bank_path, "template bank written by `gigapose onboard`")->required();
  app->add_option("--image", args->image_path, "RGB image (PNG/JPG)")->required();
  app->add_option("--mask", args->mask_path, "detection mask image (non-zero = object), same size as the image");
  app->add_option("--bbox", args->bbox_text, "detection box x,y,w,h in pixels (COCO/BOP xywh); default: tight box of --mask");
  app->add_option("--camera", args->camera_spec,
                  "intrinsics: fx,fy,cx,cy | BOP camera.json | scene_camera.json[:IM_ID] | any JSON with cam_K")
      ->required();
  app->add_option("--out", args->out_path, "write the result JSON here (default: stdout only)");
  app->add_option("--vis", args->vis_path, "write a visualisation PNG (detection, correspondences, aligned template, pose)");
  app->add_option("--gt", args->gt_path, "JSON with the ground-truth cam_R_m2c / cam_t_m2c (drawn in --vis)");
  app->add_option("--mesh", args->mesh_path, "mesh for --refine and the --vis contour (default: the bank's mesh path)");
  app->add_option("--weights", args->weights, "network weight file (default: " + DefaultWeightsDescription() + ")");
  app->add_option("--device", args->device, "cpu or cuda")->capture_default_str();
  refine->iterations = 0;
  RegisterOptions(options, registry);
  RegisterOptions(refine, registry);
  app->add_option("--refine", refine->iterations, "render-and-match refinement iterations (= --refine.iterations)");
  app->add_option("--hypotheses", refine->hypotheses, "top coarse hypotheses refined and verified (= --refine.hypotheses)");
  AddRegistryFlags(app, registry);
  AddPrecisionFlags(app, &options->network);
}

// The detection of --mask / --bbox.
Detection ReadDetection(const EstimateArgs& args, const cv::Mat& rgb) {
  GP_CHECK(!args.mask_path.empty() || !args.bbox_text.empty()) << "give a detection: --mask and/or --bbox";
  Detection detection;
  if (!args.mask_path.empty()) {
    detection.mask = ReadMask(args.mask_path);
    GP_CHECK(detection.mask.size() == rgb.size())
        << "mask '" << args.mask_path << "' is " << detection.mask.cols << "x" << detection.mask.rows << " but image '"
        << args.image_path << "' is " << rgb.cols << "x" << rgb.rows;
  }
  if (!args.bbox_text.empty()) detection.box_xywh = ParseBoxXywh(args.bbox_text);
  return detection;
}

// --vis: the estimate picture; the pose contours when the mesh is there, the GT contour with --gt.
void WriteVisualisation(const EstimateArgs& args, const cv::Mat& rgb, const Detection& detection,
                        const EstimateReport& report, const TemplateBank& bank, const std::optional<TriangleMesh>& mesh,
                        const CameraIntrinsics& camera) {
  std::optional<Rigid3d> gt;
  if (mesh && !args.gt_path.empty()) gt = ReadBopPose(ReadJsonFile(args.gt_path), "'" + args.gt_path + "'");
  WriteImageRgb(args.vis_path, DrawEstimateWithMesh(rgb, detection.mask, report, bank, mesh ? &*mesh : nullptr,
                                                    camera, gt ? &*gt : nullptr));
}

}  // namespace

int RunEstimate(int argc, char** argv) {
  CLI::App app{
      "Estimate the 6D pose of an onboarded object (its template bank) in one RGB image, from one detection "
      "(a mask and/or a box) and the camera intrinsics. Prints the top-K hypotheses (R row-major, t in mm, "
      "OpenCV camera, BOP cam_R_m2c / cam_t_m2c) and per-stage timings; with --refine / --hypotheses, the "
      "render-and-compare refined and verified pose (not in the reference).",
      "gigapose estimate"};
  EstimateArgs args;
  PoseEstimatorOptions options;
  RefinementOptions refine;
  OptionRegistry registry;
  AddEstimateFlags(&app, &args, &options, &refine, &registry);
  CLI11_PARSE(app, argc, argv);
  refine.Check();

  const TemplateBank bank = TemplateBank::Load(args.bank_path);
  const cv::Mat rgb = ReadImageRgb(args.image_path);
  const CameraIntrinsics camera = ParseCamera(args.camera_spec, rgb.cols, rgb.rows);
  const Detection detection = ReadDetection(args, rgb);
  options.weights = args.weights.empty() ? DefaultWeightsPath() : args.weights;
  options.network.device = args.device;
  auto estimator = PoseEstimator::Create(options);
  EstimateReport report = estimator->Estimate(rgb, detection, camera, bank);
  nlohmann::json out = EstimateJson(report);

  // The mesh, for refinement and the --vis pose contour (loaded only for them).
  const bool refining = refine.iterations > 0 || refine.hypotheses > 1;
  const std::string mesh_file = args.mesh_path.empty() ? bank.mesh_path : args.mesh_path;
  std::optional<TriangleMesh> mesh;
  if ((refining || !args.vis_path.empty()) && FileExists(mesh_file)) mesh = LoadBankMesh(bank, mesh_file);
  if (refining && !report.hypotheses.empty()) {
    GP_CHECK(mesh.has_value()) << "--refine / --hypotheses need the object's mesh: '" << mesh_file
                               << "' does not exist (give --mesh)";
    PoseRefiner refiner(*mesh, estimator->backend(), refine);
    const MultiHypothesisReport refined = refiner.RefineHypotheses(report, RefinementMask(detection, rgb.size()), camera);
    out = WithRefinement(out, report, refined);
    AdoptBestRefinement(refined, &report);  // the final pose in the picture
  }
  std::printf("%s\n", out.dump(2).c_str());
  if (!args.out_path.empty()) WriteJsonFile(args.out_path, out);
  if (!args.vis_path.empty()) WriteVisualisation(args, rgb, detection, report, bank, mesh, camera);
  return report.success ? 0 : 2;
}

}  // namespace gigapose
