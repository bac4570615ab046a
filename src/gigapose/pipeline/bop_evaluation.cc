#include "gigapose/pipeline/bop_evaluation.h"

#include <algorithm>
#include <cctype>
#include <map>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/bop/results_csv.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/render/depth_render_function.h"
#include "gigapose/util/check.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/timer.h"

namespace gigapose {

BopEvaluationRequest MakeBopEvaluationRequest(const std::string& dataset_dir, const std::string& results_path,
                                              const std::string& split, const std::string& targets_path,
                                              const std::string& error_types, double vsd_delta, int image_width) {
  BopEvaluationRequest request;
  request.dataset_dir = dataset_dir;
  request.results_path = results_path;
  request.split = split;
  request.targets_path = targets_path;
  request.options.error_types = ParseBopErrorTypes(error_types);
  request.options.vsd.delta = vsd_delta;
  request.options.image_width = image_width;
  return request;
}

nlohmann::json EvaluateBopResultsFile(const BopEvaluationRequest& request) {
  request.options.Check();
  const Bop19Options& options = request.options;
  BopDatasetOptions dataset_options;
  dataset_options.split = request.split;
  const BopDataset dataset(request.dataset_dir, dataset_options);
  const std::map<int, ModelInfo>& infos = dataset.ModelsInfo(true);
  const std::vector<BopTarget> targets = dataset.ReadTargets(request.targets_path);
  const BopResults results = ReadBopResults(request.results_path);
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
  json["dataset"] = request.dataset_dir;
  json["split"] = request.split;
  json["results"] = request.results_path;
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
  return json;
}

}  // namespace gigapose
