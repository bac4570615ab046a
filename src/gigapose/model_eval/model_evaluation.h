#pragma once

// Held-out evaluation of a trained model (the metrics of docs/MODEL.md, `gigapose eval-model`; layer model_eval,
// above train: uses pipeline/ and the training query renderer). Objects (evaluation_objects.h): the YCB-V models (textured, metres) and the 13
// true-size T-LESS CAD models (untextured, mm) of ../shared/data/models, and any BOP models folder (the LM-O row:
// ../shared/data/lmo-mini/models, with the symmetries of its models_eval), never used for training.
//
// Queries (pair_sampler.h RenderQueryScene: random distance, off-centre position and intrinsics, SHADED light or
// with probability flat_light_probability FLAT, random background, 0-2 other objects of the same set as occluders;
// no colour augmentation), two rotation distributions per object:
//   "uniform": uniformly random rotations (any in-plane angle; what training sees);
//   "upright": the in-plane angle about the ray to the object centre, relative to the nearest template, drawn
//              from a Laplace(0, 16 deg): close to the templates, as real test poses are (LM-O).
// Each query is estimated with the GT visible mask and with degraded masks at each target IoU (DegradeMask:
// eroded, dilated, or cut by a random half-plane, one kind drawn per query and IoU).
// The in-plane sweep: `sweep_scenes_per_object` scenes per object, each rendered at the in-plane angles
// sweep_angles_deg (about the ray, relative to the nearest template; the rest of the scene unchanged), GT mask:
// accuracy against the in-plane angle on the same views (the curve that shows whether F_ae is invariant).
//
// Errors honour the object's symmetries (the minimum over its symmetry transformations):
//   - viewpoint error: the angle between the viewing directions along the rays to the object centres
//     (geometry/template_poses.h ViewingAngleAlongRayDeg) of a retrieved template and the GT; top-1 accuracy =
//     the first retrieved template within 20 degrees, top-5 = any of the K = 5 within 20 degrees;
//   - in-plane error (deg) and scale error |s / s_gt - 1| of the final hypothesis against the GT relative
//     in-plane angle and scale to *its* template (keypoint_sampler.h formulas), median over the queries whose
//     final template is within 20 degrees (elsewhere the GT in-plane angle is not meaningful);
//   - pose: MSSD and MSPD (eval/pose_error.h) of the top hypothesis, recall at the BOP19 thresholds
//     (0.05..0.5 x diameter, 5..50 px x 640 / width), AR_MSSD, AR_MSPD; a failed estimate counts as a miss.
// Factors (GT-mask rows of both distributions): accuracy by in-plane angle, off-axis angle, projected size,
// visible fraction, occluders and light. Also: the real LM-O image of an example folder (examples/lmo_obj5):
// MSSD / MSPD / rotation / translation errors of the top-1 pose; speed: onboarding seconds per object (median,
// with stages) and coarse-pose milliseconds per detection (median over the first `speed_detections` GT-mask
// detections, per stage).

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "gigapose/eval/pose_error.h"
#include "gigapose/mesh/symmetry_detection.h"
#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/pipeline/onboarding.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/pose_refiner.h"
#include "gigapose/train/pair_sampler.h"

namespace gigapose {

struct ModelEvaluationOptions {
  // The estimator under evaluation (pose_estimator.h): its weight file (required), networks (device, bf16,
  // threads), templates (onboarding: level 1 = 162 views, the reference) and inference settings (-1 / 0 = the
  // weight file's recommendations). Its onboarding.show_progress is ignored: the evaluation shows one bar.
  PoseEstimatorOptions estimator;
  std::string models_root;                            // holds ycbv/<name>/textured.obj and tless/obj_*.stl
  // Set specs (evaluation_objects.h): "ycbv", "tless" or "NAME=DIR" (a BOP models folder).
  std::vector<std::string> object_sets = {"ycbv", "tless"};
  int max_objects_per_set = 0;                        // 0 = all
  int queries_per_object = 10;                        // per distribution
  std::vector<std::string> distributions = {"uniform", "upright"};
  double upright_scale_deg = 16.0;                    // Laplace scale of "upright"
  int sweep_scenes_per_object = 2;                    // in-plane sweep scenes (0 = no sweep)
  std::vector<double> sweep_angles_deg = {0, 22.5, 45, 67.5, 90, 112.5, 135, 157.5, 180};
  // Symmetries of one-colour objects of a set that declares none, from their geometry (evaluation_objects.h).
  bool detect_symmetries = true;
  SymmetryDetectionOptions symmetry_detection;
  // Render-and-match refinement of every synthetic query (not in the reference; Off() = the coarse output): the
  // top `refine.hypotheses` coarse hypotheses refined `refine.iterations` times and verified, the best becomes the
  // pose that is scored (retrieval and in-plane errors stay the coarse top-1's; timings exclude refinement).
  RefinementOptions refine = RefinementOptions::Off();
  std::vector<double> mask_ious = {0.9, 0.7, 0.5};    // degraded-mask conditions (the GT mask is always run)
  uint64_t seed = 20261214;                           // scenes and mask degradations
  PairSamplerOptions scene;                           // query rendering (constructor: BOP-like 640x480, no colour aug.)
  int speed_detections = 50;                          // detections timed for the speed figures
  std::string example_dir;                            // real-image example (example.json, ...); empty = skip
  std::string out_dir;                                // queries.csv, report.json, mask_iou.png; empty = none
  bool progress_bar = true;
  ModelEvaluationOptions();
  void Check() const;
};

struct ConditionMetrics {
  std::string distribution;     // "uniform", "upright" or "sweep"
  std::string condition;        // "gt" or "iou_0.70"
  double target_iou = 1, mean_iou = 1;
  int num_queries = 0, num_success = 0;
  double top1_accuracy = 0, top5_accuracy = 0;      // < 20 deg
  double median_viewpoint_error_deg = 0;            // top-1 retrieved template
  double median_inplane_error_deg = 0;              // final hypothesis, template within 20 deg
  double median_scale_error = 0;                    // |s / s_gt - 1|, same queries
  std::vector<double> mssd_recall, mspd_recall;     // per BOP threshold
  double ar_mssd = 0, ar_mspd = 0;
  double median_mssd_rel = 0;                       // MSSD / diameter
  double median_mspd_px = 0;
};

// One hypothesis of an evaluated query, in the estimate's order (a row of hypotheses.csv): what could rank it and how
// far off its view is, so that a ranking of the hypotheses can be studied without rerunning the estimator
// (docs/MODEL.md "Session 21").
struct EvaluatedHypothesis {
  int template_id = -1, retrieval_rank = -1;
  float score = 0, retrieval_score = 0;  // PoseHypothesis::score (inliers / 256) and the retrieval's
  int num_inliers = 0, num_correspondences = 0;
  double query_rotation_deg = 0;         // the query crop it was found in
  double silhouette_iou = 0;             // AlignedSilhouetteIoU: its template under its M against the query's mask
  double view_err = 0;                   // deg, symmetry-aware, of its template
};

// One evaluated query (a row of queries.csv).
struct EvaluatedQuery {
  std::string set, object, distribution, condition;  // distribution "uniform" / "upright" / "sweep"
  int query = 0;
  double sweep_angle_deg = 0;        // "sweep" rows: the rendered in-plane angle
  double iou = 1;                    // of the detection mask with the GT visible mask
  std::string degradation = "none";
  bool success = false;
  double top1_view_err = 0, best5_view_err = 0, final_view_err = 0;  // deg (inf when missing)
  double inplane_err = 0, scale_err = 0;                              // NaN unless the final template is < 20 deg
  double mssd_rel = 0, mspd_px = 0;                                   // inf when the estimate failed
  // Factors of the scene.
  double inplane_deg = 0;            // |in-plane angle about the ray| to the nearest template, [0, 180]
  double off_axis_deg = 0;           // angle between the optical axis and the ray to the object centre
  double size_px = 0;                // fx * diameter / depth
  double visible_fraction = 1;
  int num_occluders = 0;
  bool flat_light = false;
  double query_rotation_deg = 0;     // rotated query crop of the final hypothesis
  double angle_search_deg = NAN;     // the angle search's best angle (EstimateReport::angle_search_deg; NaN = none)
  EstimateTimings timings;
  std::vector<EvaluatedHypothesis> hypotheses;  // hypotheses.csv
};

// The metrics of a group of queries (recalls, AR, medians).
ConditionMetrics AggregateQueries(const std::string& distribution, const std::string& condition, double target_iou,
                                  const std::vector<EvaluatedQuery>& rows);

// One point of a curve / one bin of a factor: GT-mask queries whose factor lies in [lo, hi).
struct FactorBin {
  std::string factor;           // "inplane_sweep_deg", "inplane_deg", "off_axis_deg", "size_px", ...
  std::string label;            // "22.5", "0-20", ...
  double lo = 0, hi = 0;
  int num_queries = 0;
  double top1_accuracy = 0, top5_accuracy = 0, ar_mssd = 0, ar_mspd = 0;
};

// How flat a set's in-plane sweep is, with the noise of its sample. The sweep renders the same views at every
// angle, so a view's outcomes over the angles are paired; a view is a (object, query) pair of "sweep" rows.
//   range_points: max - min top-1 accuracy (< 20 deg) over the angles, in percentage points;
//   flat_median_points / flat_p95_points: the median and 95th percentile of the range that a curve without any
//     angle effect shows with these views (each view's outcomes permuted over the angles). A range above
//     flat_p95_points says the angle matters (p < 0.05); "flat within X points" can only be told from noise when
//     flat_median_points is well under X;
//   ci_lo_points / ci_hi_points: 5th and 95th percentiles of the range over the views resampled with replacement.
struct SweepFlatness {
  int views = 0;                // views rendered at every angle (the others are left out)
  double range_points = 0;
  double flat_median_points = 0, flat_p95_points = 0;
  double ci_lo_points = 0, ci_hi_points = 0;
};

// The flatness of the sweep rows of one set at `angles_deg`, from `resamples` permutations and bootstrap draws of
// a generator seeded with `seed` (deterministic). Views missing an angle are left out; no complete view = zeros.
SweepFlatness MeasureSweepFlatness(const std::vector<EvaluatedQuery>& rows, const std::vector<double>& angles_deg,
                                   int resamples = 2000, uint64_t seed = 1);

struct RealImageResult {
  std::string name;
  bool success = false;
  double mssd_mm = 0, mssd_rel = 0, mspd_px = 0, rotation_error_deg = 0, translation_error_mm = 0;
  double score = 0;
  nlohmann::json pose;          // R (row-major), t (mm)
};

struct SpeedResult {
  int num_objects = 0, num_detections = 0;
  double onboarding_s = 0, onboarding_render_s = 0, onboarding_ae_s = 0, onboarding_ist_s = 0;  // medians
  double onboarding_search_index_s = 0;  // median; the angle search's index (0 when it is off), in onboarding_s
  double estimate_ms = 0, preprocess_ms = 0, ae_ms = 0, retrieval_ms = 0, ist_ms = 0, ransac_ms = 0;  // medians
};

struct ModelEvaluationReport {
  // object set -> (distribution, condition) rows: per distribution, gt first, then the degraded masks.
  std::map<std::string, std::vector<ConditionMetrics>> sets;
  std::vector<EvaluatedQuery> queries;                        // every row (queries.csv, hypotheses.csv)
  // object set -> the in-plane sweep (one bin per sweep angle) and the factor bins.
  std::map<std::string, std::vector<FactorBin>> inplane_sweep, factors;
  // object set -> the sweep's range over the angles with its noise (flat = invariant).
  std::map<std::string, SweepFlatness> inplane_sweep_flatness;
  int query_rotations = 1;                                    // what the estimator used
  int canonical_crops = 0;                                    // the same (0 = no canonical second pass)
  int angle_search = 0, angle_search_grid = 0;                // the same (0 = no angle search)
  int angle_search_views = 0;                                 // the same (0 = every template)
  bool angle_search_keep_crop0 = true;                        // the same
  std::string angle_search_scoring = "patch";                 // the same
  double canonical_reuse_deg = 0;                             // the same
  bool similarity_bf16 = false;                               // the searches' similarities in bf16
  bool refine_translation = false, correct_off_axis = false;  // the coarse improvements used
  // object set -> per object: {"name", "symmetry_source", "discrete", "continuous"} (evaluation_objects.h).
  std::map<std::string, nlohmann::json> object_symmetries;
  std::vector<RealImageResult> real_images;
  SpeedResult speed;
  nlohmann::json weights_info;                                // architecture, parameter count, provenance
  nlohmann::json ToJson() const;
  std::string Markdown() const;                               // the tables of docs/MODEL.md
  std::string QueriesCsv() const;
  std::string HypothesesCsv() const;                          // one row per hypothesis of every query
};

// The factor bins of a set's GT-mask rows (uniform and upright), and the sweep's bins (one per angle).
std::vector<FactorBin> FactorBins(const std::vector<EvaluatedQuery>& rows);
std::vector<FactorBin> SweepBins(const std::vector<EvaluatedQuery>& rows, const std::vector<double>& angles_deg);

// Writes report.md, report.json, queries.csv, hypotheses.csv, mask_iou.png and inplane.png into `dir`.
void WriteEvaluationFiles(const ModelEvaluationReport& report, const std::string& dir);

// Runs everything; writes the files of options.out_dir if set. Throws naming the file on missing models.
ModelEvaluationReport EvaluateModel(const ModelEvaluationOptions& options);

enum class MaskDegradation { kErode, kDilate, kCut };
const char* MaskDegradationName(MaskDegradation kind);

// A mask whose IoU with `mask` (CV_8U, non-zero = object) is as close to `target_iou` as the kind allows:
// erosion / dilation with an elliptic kernel of the best radius, or the mask minus the part beyond a random
// line (direction from `rng`) placed by bisection. Returns the mask (0/255) and sets *iou.
cv::Mat DegradeMask(const cv::Mat& mask, double target_iou, MaskDegradation kind, std::mt19937_64& rng, double* iou);

double MaskIou(const cv::Mat& a, const cv::Mat& b);

}  // namespace gigapose
