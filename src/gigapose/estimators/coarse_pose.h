#pragma once

// Per-detection coarse pose: RANSAC on each retrieved candidate, candidate re-ordering by
// inliers / 256, and 6D pose recovery (docs/REFERENCE.md §7-§8; gigaPose.py l.538-595,
// poses.py::ObjectPoseRecovery). The method is chosen by CoarsePoseOptions::method:
//   kSimilarity2d (default): RANSAC for a 2D similarity M (RansacOptions.method: the reference's one
//     correspondence, or two with Kabsch), then RecoverPoseFromSimilarity;
//   kPnp (ablation): EstimatePosePnp from the template depth (TemplateSetGeometry.depth required).
// Torch-free.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "gigapose/estimators/pnp_pose.h"
#include "gigapose/estimators/pose_recovery.h"
#include "gigapose/estimators/ransac.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/retrieval/local_similarity.h"

namespace gigapose {

enum class CoarsePoseMethod {
  kSimilarity2d,  // the reference: 2D similarity RANSAC + closed-form recovery
  kPnp,           // ablation: 3D-to-2D EPnP from template depth (see pnp_pose.h)
};

struct CoarsePoseOptions {
  CoarsePoseMethod method = CoarsePoseMethod::kSimilarity2d;
  RansacOptions ransac;  // kSimilarity2d: pixel_threshold 14, method (default: the reference's one correspondence)
  PnpOptions pnp;        // only for method == kPnp
  PoseRecoveryOptions recovery;  // 2D methods: the reference's recovery unless an improvement is switched on
  void Check() const;
};

// One object's template set (indexed by template/view id).
struct TemplateSetGeometry {
  std::vector<Rigid3d> cam_from_obj;              // template poses T_T (mm)
  std::vector<Eigen::Matrix3d> crop_from_image;   // template crop matrices M_T
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  // template intrinsics K_T
  std::vector<cv::Mat> depth;                     // optional full-image depths (mm), for kPnp
};

struct CoarseCandidate {
  int template_id = -1;
  std::vector<PatchMatch> matches;  // retrieval's correspondences with the heads' predictions (slot order)
  // The candidate's query points live in a crop of their own (an in-plane rotated query crop, see
  // PoseEstimatorOptions::query_rotations): this 2D similarity maps its pixels to the detection's crop
  // (query_crop_from_image). RANSAC runs in the candidate's crop; its M is mapped by it before the pose
  // recovery. Identity = the reference (one crop). Not supported by CoarsePoseMethod::kPnp.
  Eigen::Matrix3d detection_crop_from_candidate_crop = Eigen::Matrix3d::Identity();
};

struct CoarsePoseHypothesis {
  int template_id = -1;
  int retrieval_rank = -1;      // position in the input (retrieval) order
  float score = 0;              // num_inliers / num_patches (the reported confidence for rank 0)
  int num_inliers = 0;
  bool failed = false;          // stored, never used to filter (as the reference)
  RansacReport ransac;          // 2D methods (M in the candidate's crop)
  Eigen::Matrix3d query_crop_from_template_crop = Eigen::Matrix3d::Identity();  // 2D methods: M in the detection's crop
  PoseRecoveryReport recovery;  // 2D methods
  PnpReport pnp;                // kPnp
  Rigid3d cam_from_obj;         // the candidate's pose (mm)
};

struct CoarsePoseReport {
  std::vector<CoarsePoseHypothesis> hypotheses;  // sorted by score, descending (stable); front = the prediction
};

CoarsePoseReport EstimateCoarsePose(const std::vector<CoarseCandidate>& candidates,
                                    const TemplateSetGeometry& templates,
                                    const Eigen::Matrix3d& query_crop_from_image, const Eigen::Matrix3d& query_K,
                                    const CoarsePoseOptions& options = {});

}  // namespace gigapose
