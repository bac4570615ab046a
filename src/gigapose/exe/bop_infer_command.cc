// gigapose bop-infer: GigaPose coarse inference over a BOP dataset from CNOS-format detections -> BOP results CSV.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "gigapose/exe/cli_io.h"
#include "gigapose/exe/model_defaults.h"
#include "gigapose/pipeline/bop_inference.h"
#include "gigapose/util/check.h"

namespace gigapose {

int RunBopInfer(int argc, char** argv) {
  CLI::App app{
      "Run GigaPose over a BOP dataset in the BOP'19 localization setting: onboard every target object from "
      "models/ (mm; banks cached in --banks), then for each target (scene, image, object, inst_count) of "
      "test_targets_bop19.json estimate the top 16 (32 for icbin) detections of the object by detection score "
      "(all detections of the image if it has none of the object, MegaPose trick) and keep the inst_count best by "
      "GigaPose score. Writes the BOP CSV (scene_id,im_id,obj_id,score,R,t,time; time = detection + estimation "
      "seconds per image) and <out>_MultiHypothesis.csv (all hypotheses, instance_id). Resumable: re-running "
      "with the same --out skips the images already complete.",
      "gigapose bop-infer"};
  BopInferenceOptions options;
  std::string device = "cpu";
  bool no_progress = false, fp32_banks = false;
  int level = 1;
  app.add_option("--dataset", options.dataset_dir, "BOP dataset folder (camera.json, models/, <split>/)")->required();
  app.add_option("--detections", options.detections_path,
                 "CNOS-format detections JSON (scene_id, image_id, category_id, bbox xywh, score, time, "
                 "segmentation RLE)")
      ->required();
  app.add_option("--out", options.out_path, "results CSV to write (appended image by image; resumable)")->required();
  app.add_option("--split", options.split, "split folder of the dataset")->capture_default_str();
  app.add_option("--targets", options.targets_path,
                 "targets JSON (relative to --dataset unless absolute; default test_targets_bop19.json)");
  app.add_option("--weights", options.weights, "network weight file (default: " + DefaultWeightsDescription() + ")");
  app.add_option("--banks", options.banks_dir, "template bank cache folder (default: <out>.banks/)");
  app.add_option("--level", level, "template icosphere level: 0 (42 views), 1 (162, the reference), 2 (642)")
      ->capture_default_str();
  app.add_option("--max-detections", options.max_detections_per_target,
                 "detections estimated per target (0 = the reference: 16, 32 for icbin)")
      ->capture_default_str();
  app.add_option("--device", device, "cpu or cuda")->capture_default_str();
  AddPrecisionFlags(&app, &options.network);
  app.add_flag("--fp32-banks", fp32_banks, "store cached bank features as float32 (default float16)");
  app.add_flag("--no-progress", no_progress, "no progress bars");
  CLI11_PARSE(app, argc, argv);

  if (options.weights.empty()) options.weights = DefaultWeightsPath();
  options.network.device = device;
  options.onboarding.render.level = level;
  options.onboarding.show_progress = !no_progress;
  options.show_progress = !no_progress;
  options.half_features = !fp32_banks;
  const BopInferenceReport r = RunBopInference(options);
  std::printf(
      "{\"csv\": \"%s\", \"multi_hypothesis_csv\": \"%s\", \"images\": %d, \"images_skipped\": %d, "
      "\"images_processed\": %d, \"targets\": %d, \"relabelled_targets\": %d, \"detections\": %d, "
      "\"empty_masks_skipped\": %d, \"estimates\": %d, \"estimates_failed\": %d, \"rows_written\": %d, "
      "\"hypothesis_rows_written\": %d, \"rows_dropped_on_resume\": %d, \"banks\": {\"onboarded\": %d, "
      "\"loaded\": %d, \"remade\": %d}, \"seconds\": {\"onboarding\": %.2f, \"estimation\": %.2f, \"total\": %.2f}}\n",
      r.csv_path.c_str(), r.multi_csv_path.c_str(), r.images, r.images_skipped, r.images_processed, r.targets,
      r.relabelled_targets, r.detections_read, r.empty_masks, r.estimates, r.estimates_failed, r.rows_written,
      r.hypothesis_rows_written, r.rows_dropped_on_resume, r.banks_onboarded, r.banks_loaded, r.banks_remade,
      r.onboarding_seconds, r.estimation_seconds, r.total_seconds);
  return 0;
}

}  // namespace gigapose
