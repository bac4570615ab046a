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
#include "gigapose/pipeline/bop_evaluation.h"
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

  const nlohmann::json json = EvaluateBopResultsFile(MakeBopEvaluationRequest(
      dataset_dir, results_path, split, targets_path, errors_text, vsd_delta, image_width));
  if (!out_path.empty()) WriteJsonFile(out_path, json);

  std::printf("BOP19 evaluation of %s (%d rows, %d evaluated, %d ignored; %d targets)\n", results_path.c_str(),
              json["rows_total"].get<int>(), json["rows_evaluated"].get<int>(), json["rows_ignored"].get<int>(),
              json["targets"].get<int>());
  std::printf("  %-8s %8s\n", "metric", "AR");
  for (const auto& [name, scores] : json["scores"].items()) std::printf("  %-8s %8.5f\n", name.c_str(), scores["AR"].get<double>());
  std::printf("  %-8s %8.5f\n", "AR", json["AR"].get<double>());
  std::printf("  mean time per image: %.3f s\n", json["average_time_per_image"].get<double>());
  for (const auto& [reason, count] : json["rows_ignored_by_reason"].items()) {
    std::printf("  ignored: %d row(s): %s\n", count.get<int>(), reason.c_str());
  }
  if (!out_path.empty()) std::printf("  report: %s\n", out_path.c_str());
  return 0;
}

}  // namespace gigapose
