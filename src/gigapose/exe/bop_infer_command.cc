// gigapose bop-infer: GigaPose coarse inference over a BOP dataset from CNOS-format detections -> BOP results CSV.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>
#include <vector>

#include "gigapose/bop/gt_detections.h"
#include "gigapose/exe/cli_io.h"
#include "gigapose/exe/model_defaults.h"
#include "gigapose/pipeline/bop_inference.h"
#include "gigapose/pipeline/estimator_options.h"
#include "gigapose/util/check.h"

namespace gigapose {

int RunBopGtDetections(int argc, char** argv) {
  CLI::App app{
      "Write CNOS-format detections made from a BOP dataset's ground truth: each GT instance of the target images "
      "(visible fraction above --min-visible) with its visible mask (mask_visib, COCO RLE), tight box, score 1 and "
      "time 0; bop-infer then measures pose accuracy without detector errors.",
      "gigapose bop-gt-detections"};
  std::string dataset_dir, split = "test", targets_path, out;
  double min_visible = 0.1;
  app.add_option("--dataset", dataset_dir, "BOP dataset folder")->required();
  app.add_option("--split", split, "split folder")->capture_default_str();
  app.add_option("--targets", targets_path, "targets JSON (default test_targets_bop19.json); 'all' = every image");
  app.add_option("--min-visible", min_visible, "skip instances with visib_fract at or below this")->capture_default_str();
  app.add_option("--out", out, "detections JSON to write")->required();
  CLI11_PARSE(app, argc, argv);
  BopDatasetOptions dataset_options;
  dataset_options.split = split;
  const BopDataset dataset(dataset_dir, dataset_options);
  const std::vector<BopTarget> targets = targets_path == "all" ? std::vector<BopTarget>() : dataset.ReadTargets(targets_path);
  const std::vector<BopDetection> detections = DetectionsFromGroundTruth(dataset, targets, min_visible);
  WriteDetections(out, detections);
  std::printf("{\"detections\": %zu, \"out\": \"%s\"}\n", detections.size(), out.c_str());
  return 0;
}

int RunBopMerge(int argc, char** argv) {
  CLI::App app{
      "Merge the results CSVs of bop-infer shards (--shard I/N; each with its _MultiHypothesis and _hypotheses "
      "files) into the files one unsharded run writes; bop-eval then scores the merged CSV.",
      "gigapose bop-merge"};
  std::vector<std::string> shards;
  std::string out;
  app.add_option("shards", shards, "the shards' results CSVs")->required();
  app.add_option("--out", out, "merged results CSV")->required();
  CLI11_PARSE(app, argc, argv);
  MergeBopResults(shards, out);
  std::printf("{\"merged\": \"%s\", \"shards\": %zu}\n", out.c_str(), shards.size());
  return 0;
}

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
  app.add_option("--inplane-smoothing-deg", options.onboarding.inplane_smoothing_deg,
                 "average each template's F_ae features with copies rotated in-plane by -+ this angle (degrees; not "
                 "in the reference; 0 = off; cached banks made otherwise are re-made)")
      ->capture_default_str();
  app.add_option("--max-detections", options.max_detections_per_target,
                 "detections estimated per target (0 = the reference: 16, 32 for icbin)")
      ->capture_default_str();
  app.add_option("--device", device, "cpu or cuda")->capture_default_str();
  AddPrecisionFlags(&app, &options.network);
  app.add_flag("--fp32-banks", fp32_banks, "store cached bank features as float32 (default float16)");
  app.add_flag("--no-progress", no_progress, "no progress bars");
  app.add_option("--refine", options.refine.iterations,
                 "render-and-match refinement iterations per hypothesis (not in the reference; 0 = off)")
      ->capture_default_str();
  app.add_option("--hypotheses", options.refine.hypotheses,
                 "top coarse hypotheses of each detection refined and verified; the best verification score is the "
                 "BOP score (1 with --refine 0 = the reference)")
      ->capture_default_str();
  app.add_flag("--depth", options.use_depth,
               "RGB-D: refinement adds ICP onto the image's depth and verification a depth-agreement term (not the "
               "reference, which is RGB-only; needs --refine or --hypotheses)");
  std::string shard;
  app.add_option("--shard", shard, "I/N: do only the images i with i % N == I (0-based), e.g. one array task each");
  OptionRegistry registry;
  RegisterOptions(&options.estimator, &registry);
  RegisterOptions(&options.refine, &registry);
  AddRegistryFlags(&app, &registry, {"similarity.", "ransac.", "recovery.", "query_rotations", "canonical_inplane", "coarse_improvements", "angle_search", "refine."});
  CLI11_PARSE(app, argc, argv);
  if (!shard.empty()) {
    GP_CHECK(std::sscanf(shard.c_str(), "%d/%d", &options.shard_index, &options.shard_count) == 2)
        << "--shard '" << shard << "' is not I/N";
  }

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
      "\"loaded\": %d, \"remade\": %d}, \"refined_hypotheses\": %d, \"rejected_refinements\": %d, "
      "\"seconds\": {\"onboarding\": %.2f, \"estimation\": %.2f, \"refinement\": %.2f, \"total\": %.2f}}\n",
      r.csv_path.c_str(), r.multi_csv_path.c_str(), r.images, r.images_skipped, r.images_processed, r.targets,
      r.relabelled_targets, r.detections_read, r.empty_masks, r.estimates, r.estimates_failed, r.rows_written,
      r.hypothesis_rows_written, r.rows_dropped_on_resume, r.banks_onboarded, r.banks_loaded, r.banks_remade,
      r.refined_hypotheses, r.rejected_refinements, r.onboarding_seconds, r.estimation_seconds, r.refinement_seconds,
      r.total_seconds);
  return 0;
}

}  // namespace gigapose
