#pragma once

// GigaPose coarse inference over a BOP dataset with CNOS-format default detections, in the BOP'19
// localization setting (docs/REFERENCE.md §3.1, §10.1), writing BOP results CSVs.
//
//   BopInferenceOptions options;
//   options.dataset_dir = "lmo"; options.detections_path = "cnos_lmo.json"; options.out_path = "gigapose_lmo.csv";
//   BopInferenceReport report = RunBopInference(options);
//
// Steps:
//  * every object of the targets (test_targets_bop19.json) is onboarded from models/obj_{id:06d}.ply (mm), or its
//    cached bank <banks_dir>/obj_{id:06d}.bank is loaded (re-made, with a message, if made with other features,
//    template level or in-plane smoothing, or from a changed mesh);
//  * per target (scene, im, obj, inst_count): that object's detections of the image, sorted by detection score
//    (stable), the top 16 kept (32 for a dataset folder named icbin); if the image has no detection of the object,
//    all detections of the image are relabelled as that object (MegaPose trick); each is estimated and the
//    inst_count best by GigaPose score (hypotheses[0].score, inliers / 256) are kept;
//  * rows: scene_id,im_id,obj_id,score,R (row-major),t (mm),time; time (s) = the image's detection time (the
//    detections' "time", 0 if absent) + our estimation time of the image (sum of EstimateReport total_ms, i.e.
//    preprocessing + F_ae + retrieval + F_ist + RANSAC; the reference times only F_ist + RANSAC, §10.1), the same
//    on every row of the image. The MultiHypothesis CSV (MultiHypothesisPath) holds all hypotheses of each kept
//    detection, instance_id = its rank among the kept detections of the target;
//  * resumable: images are processed in (scene_id, im_id) order; once an image is complete its rows are appended
//    (MultiHypothesis first, then the main CSV, each flushed) and it is recorded in <out_path>.progress. On restart a
//    partially written last line is dropped; the images before the last image of the CSV are complete, and so is
//    every image up to the recorded one when the CSV ends with a complete line; the rest (a possibly cut last image)
//    is redone. Both CSVs are first rewritten to the rows of the complete images, so nothing is lost or duplicated.
//    An existing --out that is not a BOP results CSV is an error (never overwritten).
//  * detections with an empty mask are skipped with a warning (counted in the report).
//  * refinement (not in the reference; refine.iterations > 0 or refine.hypotheses > 1): each estimated detection's
//    top refine.hypotheses poses are refined and verified (pose_refiner.h RefineHypotheses; one refiner, i.e. mesh
//    and renderer, per object); the detection's pose is the best verified one and its score the verification
//    score, which then ranks the detections of a target. The MultiHypothesis CSV holds the verified candidates
//    (best first). The time includes the refinement.
//  * <out>_hypotheses.csv: one row per written hypothesis: the template id, the query rotation, the coarse
//    GigaPose score, the retrieval score, inliers / correspondences and, when verified, the verification terms.
//  * sharding: with shard_count N > 1 this run does only the images whose index in the (scene_id, im_id) order of
//    the targets is = shard_index (mod N); MergeBopResults joins the shards' CSVs into what one run writes.

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "gigapose/geometry/rigid3.h"
#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/pipeline/feature_backend.h"
#include "gigapose/pipeline/onboarding.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/pose_refiner.h"

namespace gigapose {

struct BopInferenceOptions {
  std::string dataset_dir;       // BOP dataset root (camera.json, models/, <split>/); required
  std::string split = "test";    // split folder
  std::string detections_path;   // CNOS-format detections JSON (bop/detections.h); required
  std::string out_path;          // results CSV to write; required
  std::string targets_path;      // targets JSON (relative to the dataset unless absolute); empty = test_targets_bop19.json
  std::string weights;           // network weight file; required unless a test hook gives the backends
  std::string banks_dir;         // template bank cache; empty = <out_path>.banks/
  NetworkOptions network;        // device, bf16, batch size, threads
  OnboardingOptions onboarding;  // template level 1 (162 views), 400 mm (reference defaults)
  bool half_features = true;     // cached banks store features as float16
  int max_detections_per_target = 0;  // 0 = the reference: 16, 32 for a dataset folder named icbin (test.py l.103-113)
  bool show_progress = true;     // progress bar on stderr
  PoseEstimatorOptions estimator;  // similarity / RANSAC / query rotations (weights, network, onboarding: above)
  RefinementOptions refine = RefinementOptions::Off();  // iterations 0 and hypotheses 1 = the reference
  int shard_index = 0, shard_count = 1;  // this run does the images i with i % shard_count == shard_index
  bool use_depth = false;        // refinement and verification also use the image's depth (RGB-D; not the reference)
  bool refining() const { return refine.iterations > 0 || refine.hypotheses > 1; }
  void Check() const;
};

// One detection of the detections file, decoded.
struct InferenceDetection {
  int scene_id = 0, im_id = 0, obj_id = 0;  // obj_id = category_id
  int index = 0;                            // entry index in the detections file
  double score = 0;                         // detection score
  double time = -1;                         // detector seconds for the image, -1 if absent
  cv::Rect2d box_xywh;                      // px
  cv::Mat mask;                             // H x W CV_8U 0/1 (full image)
};

struct InferenceDetections {
  std::vector<InferenceDetection> detections;  // file order, empty masks removed
  int empty_masks = 0;                         // skipped detections
  std::vector<std::string> warnings;
};

// Reads and decodes a detections file; detections with an empty (or missing) mask are dropped and counted.
// Throws naming the file when it is missing or malformed.
InferenceDetections ReadInferenceDetections(const std::string& path);

// Test hooks. The production path (all empty) uses the networks of options.weights.
struct BopInferenceHooks {
  // A feature backend per object (e.g. the oracle, which needs the object diameter) instead of the networks.
  std::function<std::shared_ptr<FeatureBackend>(int obj_id, double diameter_mm)> backend_for_object;
  // Called before `detection` is estimated as object `obj_id` (e.g. to give an oracle backend the ground truth).
  std::function<void(const InferenceDetection& detection, int obj_id)> before_estimate;
  // Stop after this many newly written images (simulates an interruption); < 0 = no limit.
  int max_new_images = -1;
};

struct BopInferenceReport {
  std::string csv_path, multi_csv_path;
  int images = 0;                 // images with targets
  int images_skipped = 0;         // already complete in the CSV (resume)
  int images_processed = 0;       // estimated and written in this run
  int targets = 0;                // target entries
  int relabelled_targets = 0;     // targets whose image had no detection of the object (MegaPose trick)
  int detections_read = 0;        // non-empty detections in the file
  int empty_masks = 0;            // skipped detections with an empty mask
  int estimates = 0;              // Estimate calls
  int estimates_failed = 0;       // threw (bad detection) or returned no hypothesis; not written
  int estimates_unsuccessful = 0; // success = false (too few correspondences); written if it has hypotheses, as the
                                  // reference writes every detection's pose
  int rows_written = 0, hypothesis_rows_written = 0;  // in this run
  int rows_dropped_on_resume = 0; // rows of a possibly incomplete last image (and a partial line) dropped
  int banks_onboarded = 0, banks_loaded = 0, banks_remade = 0;
  double onboarding_seconds = 0, estimation_seconds = 0, total_seconds = 0;
  double refinement_seconds = 0;  // part of estimation_seconds
  int refined_hypotheses = 0, rejected_refinements = 0;
  std::vector<std::string> warnings;
};

// "out.csv" -> "out_MultiHypothesis.csv" / "out_hypotheses.csv" (any other name: + "_MultiHypothesis.csv" / ...).
std::string MultiHypothesisPath(const std::string& csv_path);
std::string HypothesesPath(const std::string& csv_path);

// Joins the CSVs of shards (each with its _MultiHypothesis and _hypotheses files) into `out_path` (and its two
// companions): the rows of every image, in (scene_id, im_id) order, each image's rows in its shard's order, i.e.
// what one unsharded run writes. Throws naming the file when a shard is missing or two shards hold one image.
void MergeBopResults(const std::vector<std::string>& shard_csvs, const std::string& out_path);

// Runs the inference. Throws gigapose::Error naming the file / value on bad input: a missing dataset, detections
// or targets file, a detection or target naming an object without a model, a detection outside the image, a bad
// weight file.
BopInferenceReport RunBopInference(const BopInferenceOptions& options, const BopInferenceHooks& hooks = {});

}  // namespace gigapose
