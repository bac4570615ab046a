#include "gigapose/pipeline/report_json.h"

namespace gigapose {

using nlohmann::json;

json PoseJson(const Rigid3d& pose) {
  std::vector<double> r(9);
  for (int k = 0; k < 9; ++k) r[k] = pose.rotation(k / 3, k % 3);
  return {{"cam_R_m2c", r}, {"cam_t_m2c", {pose.translation.x(), pose.translation.y(), pose.translation.z()}}};
}

json HypothesisJson(const PoseHypothesis& h) {
  json j = PoseJson(h.cam_from_obj);
  j["score"] = h.score;
  j["template_id"] = h.template_id;
  j["retrieval_rank"] = h.retrieval_rank;
  j["retrieval_score"] = h.retrieval_score;
  j["num_correspondences"] = h.num_correspondences;
  j["num_inliers"] = h.num_inliers;
  j["query_rotation_deg"] = h.query_rotation_deg;
  return j;
}

json EstimateJson(const EstimateReport& report) {
  json out;
  out["success"] = report.success;
  if (!report.success) out["failure_reason"] = report.failure_reason;
  if (report.success) {
    out["pose"] = PoseJson(report.hypotheses[0].cam_from_obj);
    out["score"] = report.hypotheses[0].score;
  }
  json hypotheses = json::array();
  for (const PoseHypothesis& h : report.hypotheses) hypotheses.push_back(HypothesisJson(h));
  out["hypotheses"] = hypotheses;
  out["query_rotations"] = report.query_rotations;
  if (!report.angle_search_deg.empty()) out["angle_search_deg"] = report.angle_search_deg;
  out["timings_ms"] = {{"preprocess", report.timings.preprocess_ms}, {"f_ae", report.timings.ae_ms},
                       {"retrieval", report.timings.retrieval_ms},   {"f_ist_heads", report.timings.ist_ms},
                       {"ransac_recovery", report.timings.ransac_ms}, {"total", report.timings.total_ms}};
  return out;
}

json VerificationJson(const Verification& v) {
  json j = {{"mask_iou", v.mask_iou}, {"feature_agreement", v.feature_agreement}, {"inlier_ratio", v.inlier_ratio},
            {"rendered_patches", v.rendered_patches}, {"score", v.score}, {"ms", v.ms},
            {"stages_ms", {{"render", v.render_ms}, {"f_ae", v.features_ms}}}};
  if (v.depth_agreement >= 0) j["depth_agreement"] = v.depth_agreement;
  return j;
}

json RefinementJson(const RefinementReport& refinement) {
  json iterations = json::array();
  for (const RefinementIteration& it : refinement.iterations) {
    iterations.push_back({{"matches", it.matches}, {"inliers", it.inliers}, {"accepted", it.accepted},
                          {"mean_inlier_error_px", it.mean_inlier_error_px}, {"ms", it.ms},
                          {"stages_ms", {{"render", it.render_ms}, {"crops", it.crops_ms}, {"f_ae", it.features_ms},
                                         {"match", it.match_ms}, {"pnp", it.pnp_ms}}}});
  }
  return {{"refined", refinement.refined}, {"stop_reason", refinement.stop_reason}, {"iterations", iterations},
          {"ms", refinement.total_ms}};
}

json WithRefinement(json estimate, const EstimateReport& coarse, const MultiHypothesisReport& refined) {
  json candidates = json::array();
  for (const RefinedHypothesis& r : refined.candidates) {
    json c = RefinementJson(r.refinement);
    c["hypothesis"] = r.hypothesis;
    c["template_id"] = coarse.hypotheses[r.hypothesis].template_id;
    c["pose"] = PoseJson(r.cam_from_obj);
    c["rejected"] = r.rejected;
    c["icp_iterations"] = r.icp_iterations;
    c["verification"] = VerificationJson(r.verification);
    c["coarse_verification"] = VerificationJson(r.coarse_verification);
    candidates.push_back(c);
  }
  estimate["refinement"] = {{"best", refined.best}, {"candidates", candidates}, {"total_ms", refined.total_ms}};
  if (const RefinedHypothesis* best = refined.Best()) {
    if (!coarse.hypotheses.empty()) {
      estimate["coarse_pose"] = PoseJson(coarse.hypotheses[0].cam_from_obj);
      estimate["coarse_score"] = coarse.hypotheses[0].score;
    }
    estimate["pose"] = PoseJson(best->cam_from_obj);
    estimate["score"] = best->verification.score;
  }
  return estimate;
}

}  // namespace gigapose
