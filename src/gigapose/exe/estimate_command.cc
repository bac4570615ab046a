// gigapose estimate: the 6D pose of an onboarded object in one RGB image, from one detection.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <optional>
#include <nlohmann/json.hpp>

#include "gigapose/exe/cli_io.h"
#include "gigapose/exe/model_defaults.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/pipeline/line_plot.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/pose_refiner.h"
#include "gigapose/pipeline/visualization.h"
#include "gigapose/render/renderer.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {
namespace {

nlohmann::json PoseJson(const Rigid3d& pose) {
  std::vector<double> r(9);
  for (int k = 0; k < 9; ++k) r[k] = pose.rotation(k / 3, k % 3);
  return {{"cam_R_m2c", r}, {"cam_t_m2c", {pose.translation.x(), pose.translation.y(), pose.translation.z()}}};
}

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

CorrespondenceMethod ParseMethod(const std::string& text) {
  if (text == "one") return CorrespondenceMethod::kOneCorrespondence;
  if (text == "kabsch") return CorrespondenceMethod::kTwoCorrespondenceKabsch;
  if (text == "pnp") return CorrespondenceMethod::kPnp;
  GP_THROW() << "unknown --method '" << text << "' (one, kabsch, pnp)";
}

}  // namespace

int RunEstimate(int argc, char** argv) {
  CLI::App app{
      "Estimate the 6D pose of an onboarded object (its template bank) in one RGB image, from one detection "
      "(a mask and/or a box) and the camera intrinsics. Prints the top-K hypotheses (R row-major, t in mm, "
      "OpenCV camera, BOP cam_R_m2c / cam_t_m2c) and per-stage timings.",
      "gigapose estimate"};
  std::string bank_path, image_path, mask_path, bbox_text, camera_spec, out_path, vis_path, weights, device = "cpu",
      method = "one", gt_path, mesh_path;
  app.add_option("--bank", bank_path, "template bank written by `gigapose onboard`")->required();
  app.add_option("--image", image_path, "RGB image (PNG/JPG)")->required();
  app.add_option("--mask", mask_path, "detection mask image (non-zero = object), same size as the image");
  app.add_option("--bbox", bbox_text, "detection box x,y,w,h in pixels (COCO/BOP xywh); default: tight box of --mask");
  app.add_option("--camera", camera_spec,
                 "intrinsics: fx,fy,cx,cy | BOP camera.json | scene_camera.json[:IM_ID] | any JSON with cam_K")
      ->required();
  app.add_option("--out", out_path, "write the result JSON here (default: stdout only)");
  app.add_option("--vis", vis_path, "write a visualisation PNG (detection, correspondences, aligned template, pose)");
  app.add_option("--gt", gt_path, "JSON with the ground-truth cam_R_m2c / cam_t_m2c (drawn in --vis)");
  app.add_option("--mesh", mesh_path, "mesh for the --vis pose contour (default: the bank's mesh path)");
  app.add_option("--weights", weights, "network weight file (default: " + DefaultWeightsDescription() + ")");
  app.add_option("--method", method, "one (the reference: one correspondence + predicted scale/rotation), kabsch "
                                     "(two-correspondence 2D similarity), pnp (EPnP from template depth)")
      ->capture_default_str();
  app.add_option("--device", device, "cpu or cuda")->capture_default_str();
  int refine_iterations = 0;
  app.add_option("--refine", refine_iterations,
                 "render-and-match refinement of the top pose with N iterations (not in the reference; needs the "
                 "mesh: --mesh or the bank's mesh path); 0 = off")
      ->capture_default_str()
      ->check(CLI::Range(0, 20));
  NetworkOptions network;
  AddPrecisionFlags(&app, &network);
  CLI11_PARSE(app, argc, argv);
  GP_CHECK(!mask_path.empty() || !bbox_text.empty()) << "give a detection: --mask and/or --bbox";

  const TemplateBank bank = TemplateBank::Load(bank_path);
  const cv::Mat rgb = ReadImageRgb(image_path);
  const CameraIntrinsics camera = ParseCamera(camera_spec, rgb.cols, rgb.rows);
  Detection detection;
  if (!mask_path.empty()) {
    detection.mask = ReadMask(mask_path);
    GP_CHECK(detection.mask.size() == rgb.size())
        << "mask '" << mask_path << "' is " << detection.mask.cols << "x" << detection.mask.rows << " but image '"
        << image_path << "' is " << rgb.cols << "x" << rgb.rows;
  }
  if (!bbox_text.empty()) detection.box_xywh = ParseBoxXywh(bbox_text);

  PoseEstimatorOptions options;
  options.weights = weights.empty() ? DefaultWeightsPath() : weights;
  options.network.device = device;
  options.network.bf16 = network.bf16;
  options.network.force_fp32 = network.force_fp32;
  options.coarse.ransac.method = ParseMethod(method);
  auto estimator = PoseEstimator::Create(options);
  EstimateReport report = estimator->Estimate(rgb, detection, camera, bank);

  // The mesh, for --refine and the --vis pose contour (loaded only for them).
  const std::string mesh_file = mesh_path.empty() ? bank.mesh_path : mesh_path;
  std::optional<TriangleMesh> mesh;
  if ((refine_iterations > 0 || !vis_path.empty()) && FileExists(mesh_file)) {
    MeshLoadOptions load;
    load.units = ParseMeshUnits(bank.mesh_units);  // the units the bank was onboarded with
    mesh = LoadMesh(mesh_file, load);
  }
  std::optional<RefinementReport> refinement;
  std::optional<Rigid3d> coarse_pose;
  if (refine_iterations > 0 && report.success) {
    GP_CHECK(mesh.has_value()) << "--refine needs the object's mesh: '" << mesh_file
                               << "' does not exist (give --mesh)";
    RefinementOptions refine_options;
    refine_options.iterations = refine_iterations;
    PoseRefiner refiner(*mesh, estimator->backend(), refine_options);
    coarse_pose = report.hypotheses[0].cam_from_obj;
    refinement = refiner.Refine(report, camera, *coarse_pose);
    report.hypotheses[0].cam_from_obj = refinement->cam_from_obj;  // the final pose everywhere below
  }

  nlohmann::json out;
  out["success"] = report.success;
  if (!report.success) out["failure_reason"] = report.failure_reason;
  if (report.success) {
    out["pose"] = PoseJson(report.hypotheses[0].cam_from_obj);
    out["score"] = report.hypotheses[0].score;
  }
  nlohmann::json hypotheses = nlohmann::json::array();
  for (const PoseHypothesis& h : report.hypotheses) {
    nlohmann::json j = PoseJson(h.cam_from_obj);
    j["score"] = h.score;
    j["template_id"] = h.template_id;
    j["retrieval_rank"] = h.retrieval_rank;
    j["retrieval_score"] = h.retrieval_score;
    j["num_correspondences"] = h.num_correspondences;
    j["num_inliers"] = h.num_inliers;
    hypotheses.push_back(j);
  }
  out["hypotheses"] = hypotheses;
  if (refinement) {
    out["coarse_pose"] = PoseJson(*coarse_pose);
    nlohmann::json iterations = nlohmann::json::array();
    for (const RefinementIteration& it : refinement->iterations) {
      iterations.push_back({{"matches", it.matches}, {"inliers", it.inliers}, {"accepted", it.accepted},
                            {"mean_inlier_error_px", it.mean_inlier_error_px}, {"ms", it.ms}});
    }
    out["refinement"] = {{"refined", refinement->refined}, {"stop_reason", refinement->stop_reason},
                         {"iterations", iterations}, {"total_ms", refinement->total_ms}};
  }
  out["timings_ms"] = {{"preprocess", report.timings.preprocess_ms}, {"f_ae", report.timings.ae_ms},
                       {"retrieval", report.timings.retrieval_ms},   {"f_ist_heads", report.timings.ist_ms},
                       {"ransac_recovery", report.timings.ransac_ms}, {"total", report.timings.total_ms}};
  std::printf("%s\n", out.dump(2).c_str());
  if (!out_path.empty()) WriteJsonFile(out_path, out);

  if (!vis_path.empty()) {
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
      if (!gt_path.empty()) vis.gt_mask = renderer->Render({{0, ReadPoseJson(gt_path)}}, camera).ForegroundMask();
    }
    WriteImageRgb(vis_path, DrawEstimate(vis, report, bank));
  }
  return report.success ? 0 : 2;
}

}  // namespace gigapose
