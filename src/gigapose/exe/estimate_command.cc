// gigapose estimate: the 6D pose of an onboarded object in one RGB image, from one detection.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <optional>
#include <nlohmann/json.hpp>

#include "gigapose/exe/cli_io.h"
#include "gigapose/exe/model_defaults.h"
#include "gigapose/image/image_io.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/pipeline/estimator_options.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/pose_refiner.h"
#include "gigapose/pipeline/report_json.h"
#include "gigapose/render/renderer.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/visualization/visualization.h"

namespace gigapose {
namespace {

// {"cam_R_m2c": [9], "cam_t_m2c": [3]} anywhere at the top level of a JSON file (e.g. examples/*/example.json).
Rigid3d ReadPoseJson(const std::string& path) {
  const nlohmann::json json = ReadJsonFile(path);
  try {
    const std::vector<double> r = json.at("cam_R_m2c"), t = json.at("cam_t_m2c");
    GP_CHECK(r.size() == 9 && t.size() == 3) << "'" << path << "': cam_R_m2c needs 9 values and cam_t_m2c 3";
    return RigidFromBop(r.data(), t.data());
  } catch (const nlohmann::json::exception& e) {
    GP_THROW() << "'" << path << "' has no pose (cam_R_m2c, cam_t_m2c): " << e.what();
  }
}

struct EstimateArgs {
  std::string bank_path, image_path, mask_path, bbox_text, camera_spec, out_path, vis_path, weights, gt_path, mesh_path;
  std::string device = "cpu";
};

// The detection of --mask / --bbox; the mask is the box when only a box is given (for the verification).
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

cv::Mat DetectionMask(const Detection& detection, const cv::Size& size) {
  if (!detection.mask.empty()) return detection.mask != 0;
  cv::Mat mask = cv::Mat::zeros(size, CV_8U);
  const cv::Rect2d& b = *detection.box_xywh;
  mask(cv::Rect(cv::Point(static_cast<int>(b.x), static_cast<int>(b.y)),
                cv::Point(static_cast<int>(b.x + b.width), static_cast<int>(b.y + b.height))) &
       cv::Rect(0, 0, size.width, size.height)) = 255;
  return mask;
}

void WriteVisualisation(const EstimateArgs& args, const cv::Mat& rgb, const Detection& detection,
                        const EstimateReport& report, const TemplateBank& bank, const std::optional<TriangleMesh>& mesh,
                        const CameraIntrinsics& camera) {
  VisualizationInputs vis;
  vis.rgb = rgb;
  vis.detection_mask = detection.mask;
  if (mesh) {
    RendererOptions render_options;
    render_options.width = rgb.cols;
    render_options.height = rgb.rows;
    auto renderer = Renderer::Create(render_options);
    renderer->AddMesh(0, *mesh);
    if (!report.hypotheses.empty()) {
      vis.pose_mask = renderer->Render({{0, report.hypotheses[0].cam_from_obj}}, camera).ForegroundMask();
    }
    if (!args.gt_path.empty()) vis.gt_mask = renderer->Render({{0, ReadPoseJson(args.gt_path)}}, camera).ForegroundMask();
  }
  WriteImageRgb(args.vis_path, DrawEstimate(vis, report, bank));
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
  app.add_option("--bank", args.bank_path, "template bank written by `gigapose onboard`")->required();
  app.add_option("--image", args.image_path, "RGB image (PNG/JPG)")->required();
  app.add_option("--mask", args.mask_path, "detection mask image (non-zero = object), same size as the image");
  app.add_option("--bbox", args.bbox_text, "detection box x,y,w,h in pixels (COCO/BOP xywh); default: tight box of --mask");
  app.add_option("--camera", args.camera_spec,
                 "intrinsics: fx,fy,cx,cy | BOP camera.json | scene_camera.json[:IM_ID] | any JSON with cam_K")
      ->required();
  app.add_option("--out", args.out_path, "write the result JSON here (default: stdout only)");
  app.add_option("--vis", args.vis_path, "write a visualisation PNG (detection, correspondences, aligned template, pose)");
  app.add_option("--gt", args.gt_path, "JSON with the ground-truth cam_R_m2c / cam_t_m2c (drawn in --vis)");
  app.add_option("--mesh", args.mesh_path, "mesh for --refine and the --vis contour (default: the bank's mesh path)");
  app.add_option("--weights", args.weights, "network weight file (default: " + DefaultWeightsDescription() + ")");
  app.add_option("--device", args.device, "cpu or cuda")->capture_default_str();
  PoseEstimatorOptions options;
  RefinementOptions refine;
  refine.iterations = 0;
  OptionRegistry registry;
  RegisterOptions(&options, &registry);
  RegisterOptions(&refine, &registry);
  app.add_option("--refine", refine.iterations, "render-and-match refinement iterations (= --refine.iterations)");
  app.add_option("--hypotheses", refine.hypotheses, "top coarse hypotheses refined and verified (= --refine.hypotheses)");
  AddRegistryFlags(&app, &registry);
  AddPrecisionFlags(&app, &options.network);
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
  if ((refining || !args.vis_path.empty()) && FileExists(mesh_file)) {
    MeshLoadOptions load;
    load.units = ParseMeshUnits(bank.mesh_units);  // the units the bank was onboarded with
    mesh = LoadMesh(mesh_file, load);
  }
  if (refining && !report.hypotheses.empty()) {
    GP_CHECK(mesh.has_value()) << "--refine / --hypotheses need the object's mesh: '" << mesh_file
                               << "' does not exist (give --mesh)";
    PoseRefiner refiner(*mesh, estimator->backend(), refine);
    const MultiHypothesisReport refined = refiner.RefineHypotheses(report, DetectionMask(detection, rgb.size()), camera);
    out = WithRefinement(out, report, refined);
    if (const RefinedHypothesis* best = refined.Best()) {
      report.hypotheses[0].cam_from_obj = best->cam_from_obj;  // the final pose in the picture
    }
  }
  std::printf("%s\n", out.dump(2).c_str());
  if (!args.out_path.empty()) WriteJsonFile(args.out_path, out);
  if (!args.vis_path.empty()) WriteVisualisation(args, rgb, detection, report, bank, mesh, camera);
  return report.success ? 0 : 2;
}

}  // namespace gigapose
