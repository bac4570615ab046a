#pragma once

// The BOP'19 6D localization evaluation (scripts/eval_bop19_pose.py = eval_calc_errors.py +
// eval_calc_scores.py, pose_matching.py, score.py; docs/REFERENCE.md §12; the "Gotchas" of
// testdata/bop_metrics/README.md):
//
//  * per target (scene, image, obj) the estimates of that object are stable-sorted by descending
//    score and the first inst_count are evaluated (n_top = -1), against every GT of that object;
//  * raw errors: MSSD (mm, +inf if |t_e - t_g| >= diameter), MSPD (px), VSD (per tau; all 1 if the
//    projected bounding spheres do not overlap);
//  * scoring: MSSD / diameter, MSPD * 640 / image width; valid GTs = per image and object the
//    inst_count most visible (visib_gt_min = -1); greedy matching in score order, error < th strictly;
//    recall = TP / #valid GTs pooled over all targets; AR per metric = mean of its recalls
//    (VSD: 10 tau x 10 theta), AR = mean of the computed metrics' ARs.
//
// The evaluator does not render by itself: VSD takes a DepthRenderer (the CLI passes the project's
// OpenGL renderer with the models_eval meshes).

#include <functional>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/bop/results_csv.h"
#include "gigapose/eval/pose_error.h"

namespace gigapose {

// Renders the depth (CV_32F, camera z in mm, 0 = background; height x width) of object `obj_id` at
// cam_from_obj (R, t mm) with intrinsics K.
using DepthRenderer = std::function<cv::Mat(int obj_id, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                            const Eigen::Matrix3d& K, int width, int height)>;
// The evaluation point set of an object (3xN model vertices in mm; BOP: all models_eval vertices).
using ModelPointsProvider = std::function<Eigen::Matrix3Xd(int obj_id)>;

enum class BopErrorType { kVsd, kMssd, kMspd };
const char* BopErrorTypeName(BopErrorType type);  // "vsd", "mssd", "mspd"
// Parses a comma-separated list such as "mssd,mspd,vsd" (throws on unknown names).
std::vector<BopErrorType> ParseBopErrorTypes(const std::string& text);

struct Bop19Options {
  std::vector<BopErrorType> error_types = {BopErrorType::kVsd, BopErrorType::kMssd, BopErrorType::kMspd};
  double max_sym_disc_step = 0.01;  // eval_bop19_pose.py
  VsdOptions vsd;                   // delta 15 mm (itodd: 5), taus np.arange(0.05, 0.51, 0.05), step cost
  std::vector<double> vsd_thresholds = BopArange(0.05, 0.51, 0.05);   // theta_VSD
  std::vector<double> mssd_thresholds = BopArange(0.05, 0.51, 0.05);  // x diameter
  std::vector<double> mspd_thresholds = BopArange(5, 51, 5);          // px (after x 640 / width)
  int image_width = 0;  // for the MSPD factor 640 / width; 0 = camera.json width of the dataset
  bool keep_matches = false;  // fill MetricScores::matches (per threshold; memory grows with #GT x #thresholds)
  void Check() const;
};

// One evaluated estimate (eval_calc_errors.py output entry). errors: gt_id -> raw errors
// (one value; VSD: one per tau). est_id = index within its (scene, image, obj) group in file order.
struct EstimateErrors {
  int scene_id = 0, im_id = 0, obj_id = 0, est_id = 0;
  double score = 0;
  int line = 0;  // CSV line
  std::map<int, std::vector<double>> errors;
};

// One GT's match at one threshold (eval_calc_scores.py match list).
struct GtMatch {
  int scene_id = 0, im_id = 0, obj_id = 0, gt_id = 0;
  int est_id = -1;     // -1 = unmatched
  double score = -1;   // -1 = unmatched
  double error = -1;   // normalised error of the match, -1 = unmatched
  bool valid = false;
  double visib_fract = -1;
};

struct MetricScores {
  BopErrorType type = BopErrorType::kMssd;
  // One entry per scored threshold. VSD: tau-major pairs (tau_i, theta_j), 100 entries.
  std::vector<double> thresholds;
  std::vector<double> taus;  // VSD only, aligned with thresholds
  std::vector<double> recalls;
  std::vector<int> tp_counts;
  int targets_count = 0;
  double ar = 0;
  std::map<int, std::vector<double>> obj_recalls;  // obj_id -> recall per threshold
  std::map<int, int> obj_targets;                  // obj_id -> #valid GTs
  std::vector<EstimateErrors> errors;
  std::vector<std::vector<GtMatch>> matches;       // per threshold (if keep_matches)
};

struct Bop19Report {
  std::map<BopErrorType, MetricScores> metrics;
  double ar = 0;                          // mean of the metric ARs
  double average_time_per_image = -1;     // over every image of the CSV; -1 if any time is negative
  int rows_total = 0;
  int rows_evaluated = 0;
  std::map<std::string, int> rows_ignored;  // reason -> count (no estimate is dropped silently)
  std::vector<std::string> issues;          // one line per ignored row (first 1000), naming its CSV line
  int targets = 0;                          // #target entries
  double seconds_errors = 0, seconds_scoring = 0;
};

// Evaluates `estimates` against `dataset` for `targets`. models_info: diameters and symmetries
// (BOP: models_eval/models_info.json). `renderer` is required only when VSD is requested.
Bop19Report EvaluateBop19(const BopDataset& dataset, const std::vector<BopTarget>& targets,
                          const std::vector<BopEstimate>& estimates, const std::map<int, ModelInfo>& models_info,
                          const ModelPointsProvider& points, const DepthRenderer& renderer,
                          const Bop19Options& options = Bop19Options());

// Matches and scores precomputed errors (eval_calc_scores.py for one error type); exposed for tests.
// Entry k compares element error_index[k] of each error vector (VSD: the tau index; else 0) with
// thresholds[k]. `normalise` maps (obj_id, raw error) to the value compared with the thresholds.
MetricScores ScoreErrors(const BopDataset& dataset, const std::vector<BopTarget>& targets,
                         const std::vector<EstimateErrors>& errors, BopErrorType type,
                         const std::vector<double>& thresholds, const std::vector<int>& error_index,
                         const std::function<double(int obj_id, double raw)>& normalise, bool keep_matches);

}  // namespace gigapose
