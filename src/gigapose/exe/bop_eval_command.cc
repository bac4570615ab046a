// `gigapose bop-eval --dataset DIR --results results.csv [--split test] [--targets FILE] [--out scores.json]
//  [--errors mssd,mspd,vsd]`: the BOP'19 evaluation (eval/bop19_evaluator.h) of a results CSV, with the
// project's OpenGL renderer for VSD and the models_eval meshes. Writes a JSON report and prints a short table.

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <map>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/bop/results_csv.h"
#include "gigapose/eval/bop19_evaluator.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/render/depth_render_function.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/timer.h"

namespace gigapose {

int RunBopEval(int argc, char** argv) {
  CLI::App app{
      "Evaluate a BOP results CSV (scene_id,im_id,obj_id,score,R,t,time) with the BOP'19 protocol of bop_toolkit "
      "(eval_bop19_pose.py): VSD (delta 15 mm, tau and theta 0.05..0.5), MSSD (0.05..0.5 x diameter) and MSPD "
      "(5..50 px x 640/width), n_top = inst_count, visib_gt_min = -1. Errors use the models_eval meshes and "
      "models_eval/models_info.json. Prints a table and writes a JSON report with AR, AR_VSD, AR_MSSD, AR_MSPD, "
      "per-object recalls, mean time per image and every ignored row with its reason."};
  std::string dataset_dir, results_path, split = "test", targets_path, out_path, errors_text = "vsd,mssd,mspd";
  double vsd_delta = 15.0;
  int image_width = 0;
  app.add_option("--dataset", dataset_dir, "BOP dataset folder (camera.json, models_eval/, <split>/...)")->required();
  app.add_option("--results", results_path, "Results CSV in the BOP format (header optional)")->required();
  app.add_option("--split", split, "Split folder of the dataset (test, test_primesense, val, ...)");
  app.add_option("--targets", targets_path,
                 "Targets JSON (list of {scene_id, im_id, obj_id, inst_count}); default: "
                 "<dataset>/test_targets_bop19.json (a relative path is tried as given, then in the dataset)");
  app.add_option("--out", out_path, "Write the JSON report here (default: only the table on stdout)");
  app.add_option("--errors", errors_text, "Comma-separated error types to compute: vsd, mssd, mspd");
  app.add_option("--vsd-delta", vsd_delta, "VSD misalignment tolerance delta in mm (BOP19: 15; 5 for ITODD)");
  app.add_option("--image-width", image_width,
                 "Image width (px) for the MSPD factor 640/width; default: camera.json width of the dataset");
  CLI11_PARSE(app, argc, argv);

  Bop19Options options;
  options.error_types = ParseBopErrorTypes(errors_text);
  options.vsd.delta = vsd_delta;
  options.image_width = image_width;
  BopDatasetOptions dataset_options;
  dataset_options.split = split;
  const BopDataset dataset(dataset_dir, dataset_options);
  const std::map<int, ModelInfo>& infos = dataset.ModelsInfo(true);
  const std::vector<BopTarget> targets = dataset.ReadTargets(targets_path);
  const BopResults results = ReadBopResults(results_path);
  GP_LOG(INFO) << "bop-eval: " << results.estimates.size() << " estimates, " << targets.size() << " targets";

  std::map<int, TriangleMesh> meshes;
  auto mesh_of = [&](int obj_id) -> const TriangleMesh& {
    auto it = meshes.find(obj_id);
    if (it != meshes.end()) return it->second;
    MeshLoadOptions mesh_options;
    mesh_options.units = MeshUnits::kMillimetres;
    mesh_options.load_textures = false;
    return meshes[obj_id] = LoadMesh(dataset.ModelPath(obj_id, true), mesh_options);
  };
  ModelPointsProvider points = [&](int obj_id) {
    const TriangleMesh& mesh = mesh_of(obj_id);
    return VerticesAsMatrix(mesh);
  };
  DepthRenderer depth_renderer;
  const bool want_vsd =
      std::find(options.error_types.begin(), options.error_types.end(), BopErrorType::kVsd) != options.error_types.end();
  if (want_vsd) depth_renderer = MakeDepthRenderFunction(mesh_of);
  Timer timer;
  const Bop19Report report = EvaluateBop19(dataset, targets, results.estimates, infos, points, depth_renderer, options);
  const double seconds = timer.ElapsedSeconds();

  nlohmann::json json;
  json["dataset"] = dataset_dir;
  json["split"] = split;
  json["results"] = results_path;
  json["AR"] = report.ar;
  for (const auto& [type, scores] : report.metrics) {
    const std::string name = BopErrorTypeName(type);
    std::string upper = name;
    for (char& c : upper) c = static_cast<char>(std::toupper(c));
    json["AR_" + upper] = scores.ar;
    nlohmann::json m;
    m["AR"] = scores.ar;
    m["thresholds"] = scores.thresholds;
    if (!scores.taus.empty()) m["taus"] = scores.taus;
    m["recalls"] = scores.recalls;
    m["tp_counts"] = scores.tp_counts;
    m["targets_count"] = scores.targets_count;
    nlohmann::json objs = nlohmann::json::object();
    for (const auto& [obj_id, recalls] : scores.obj_recalls) {
      double sum = 0;
      for (double r : recalls) sum += r;
      objs[std::to_string(obj_id)] = {{"mean_recall", recalls.empty() ? 0.0 : sum / recalls.size()},
                                      {"recalls", recalls},
                                      {"targets", scores.obj_targets.at(obj_id)}};
    }
    m["obj_recalls"] = objs;
    json["scores"][name] = m;
  }
  json["average_time_per_image"] = report.average_time_per_image;
  json["rows_total"] = report.rows_total;
  json["rows_evaluated"] = report.rows_evaluated;
  int ignored = 0;
  for (const auto& [reason, count] : report.rows_ignored) ignored += count;
  json["rows_ignored"] = ignored;
  json["rows_ignored_by_reason"] = report.rows_ignored;
  json["ignored_rows"] = report.issues;
  json["targets"] = report.targets;
  json["seconds"] = {{"errors", report.seconds_errors}, {"scoring", report.seconds_scoring}, {"total", seconds}};
  if (!out_path.empty()) WriteJsonFile(out_path, json);

  std::printf("BOP19 evaluation of %s (%d rows, %d evaluated, %d ignored; %d targets)\n", results_path.c_str(),
              report.rows_total, report.rows_evaluated, ignored, report.targets);
  std::printf("  %-8s %8s\n", "metric", "AR");
  for (const auto& [type, scores] : report.metrics) std::printf("  %-8s %8.5f\n", BopErrorTypeName(type), scores.ar);
  std::printf("  %-8s %8.5f\n", "AR", report.ar);
  std::printf("  mean time per image: %.3f s\n", report.average_time_per_image);
  for (const auto& [reason, count] : report.rows_ignored) std::printf("  ignored: %d row(s): %s\n", count, reason.c_str());
  if (!out_path.empty()) std::printf("  report: %s\n", out_path.c_str());
  return 0;
}

}  // namespace gigapose
