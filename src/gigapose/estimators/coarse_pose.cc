#include "gigapose/estimators/coarse_pose.h"

#include "gigapose/util/check.h"

namespace gigapose {

void CoarsePoseOptions::Check() const {
  ransac.Check();
  if (method == CoarsePoseMethod::kPnp) pnp.Check();
}

CoarsePoseReport EstimateCoarsePose(const std::vector<CoarseCandidate>& candidates,
                                    const TemplateSetGeometry& templates,
                                    const Eigen::Matrix3d& query_crop_from_image, const Eigen::Matrix3d& query_K,
                                    const CoarsePoseOptions& options) {
  options.Check();
  GP_CHECK(templates.cam_from_obj.size() == templates.crop_from_image.size())
      << "EstimateCoarsePose: " << templates.cam_from_obj.size() << " template poses vs "
      << templates.crop_from_image.size() << " crop matrices";
  const bool pnp = options.method == CoarsePoseMethod::kPnp;
  if (pnp) {
    GP_CHECK(templates.depth.size() == templates.cam_from_obj.size())
        << "EstimateCoarsePose: method kPnp needs one template depth per view, got " << templates.depth.size()
        << " for " << templates.cam_from_obj.size() << " views";
  }
  std::vector<CoarsePoseHypothesis> hyps;
  std::vector<RansacReport> for_order;
  for (size_t k = 0; k < candidates.size(); ++k) {
    const CoarseCandidate& c = candidates[k];
    GP_CHECK(c.template_id >= 0 && c.template_id < static_cast<int>(templates.cam_from_obj.size()))
        << "EstimateCoarsePose: template id " << c.template_id << " out of range [0, "
        << templates.cam_from_obj.size() << ")";
    CoarsePoseHypothesis h;
    h.template_id = c.template_id;
    h.retrieval_rank = static_cast<int>(k);
    const Rigid3d& tpose = templates.cam_from_obj[c.template_id];
    const Eigen::Matrix3d& tcrop = templates.crop_from_image[c.template_id];
    const bool own_crop = !c.detection_crop_from_candidate_crop.isIdentity(0.0);
    if (pnp) {
      GP_CHECK(!own_crop) << "EstimateCoarsePose: method kPnp does not support rotated query crops";
      TemplateDepthView view{templates.depth[c.template_id], tpose, tcrop, templates.K};
      h.pnp = EstimatePosePnp(c.matches, view, query_crop_from_image, query_K, options.pnp);
      h.num_inliers = h.pnp.num_inliers;
      h.failed = h.pnp.failed;
      h.cam_from_obj = h.pnp.cam_from_obj;
    } else {
      h.ransac = EstimateSimilarityRansac(c.matches, options.ransac);
      h.num_inliers = h.ransac.num_inliers;
      h.failed = h.ransac.failed;
      h.query_crop_from_template_crop = c.detection_crop_from_candidate_crop * h.ransac.query_crop_from_template_crop;
      h.recovery = RecoverPoseFromSimilarity(h.query_crop_from_template_crop, tpose, tcrop, templates.K,
                                             query_crop_from_image, query_K, options.recovery);
      h.cam_from_obj = h.recovery.cam_from_obj;
    }
    h.score = static_cast<float>(h.num_inliers) / options.ransac.num_patches;
    RansacReport count;
    count.num_inliers = h.num_inliers;
    for_order.push_back(count);
    hyps.push_back(std::move(h));
  }
  CoarsePoseReport report;
  for (int i : OrderCandidatesByScore(for_order)) report.hypotheses.push_back(hyps[i]);
  return report;
}

}  // namespace gigapose
