#pragma once

// The one JSON form of estimation results, used by `gigapose estimate`, `gigapose demo` and the Python API
// (to_dict), so that every consumer sees the same keys:
//   pose:        {"cam_R_m2c": [9, row-major], "cam_t_m2c": [3, mm]}   (BOP names)
//   hypothesis:  pose + score, template_id, retrieval_rank, retrieval_score, num_correspondences, num_inliers,
//                query_rotation_deg
//   estimate:    success, failure_reason (when not), pose + score (the top hypothesis, when successful),
//                hypotheses [...], query_rotations, timings_ms {preprocess, f_ae, retrieval, f_ist_heads,
//                ransac_recovery, total}
//   refinement:  (WithRefinement) pose + score = the verified best, coarse_pose, coarse_score, candidates [
//                {hypothesis, template_id, pose, refined, rejected, stop_reason, iterations [...], verification
//                {mask_iou, feature_agreement, inlier_ratio, score}, coarse_verification {...}, ms}], total_ms

#include <nlohmann/json.hpp>

#include "gigapose/geometry/rigid3.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/pose_refiner.h"

namespace gigapose {

nlohmann::json PoseJson(const Rigid3d& cam_from_obj);
nlohmann::json HypothesisJson(const PoseHypothesis& hypothesis);
nlohmann::json EstimateJson(const EstimateReport& report);
nlohmann::json VerificationJson(const Verification& verification);
nlohmann::json RefinementJson(const RefinementReport& refinement);
// `estimate` (EstimateJson) with the refined result: "pose" and "score" become the best verified candidate's,
// "coarse_pose" / "coarse_score" keep the coarse top-1, "refinement" holds every candidate.
nlohmann::json WithRefinement(nlohmann::json estimate, const EstimateReport& coarse,
                              const MultiHypothesisReport& refined);

}  // namespace gigapose
