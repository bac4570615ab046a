#pragma once

// Render-and-match refinement of a coarse pose. Not part of the reference (GigaPose leaves refinement to
// MegaPose); off unless a caller runs it. It removes what the coarse stage cannot: the out-of-plane
// discretisation of the 162 templates, the perspective difference between the 400 mm templates and the query,
// and the on-axis approximation of the recovery (docs/BENCHMARKS.md "Geometric chain (oracle)").
//
//   PoseRefiner refiner(mesh, estimator->backend());             // mesh in mm, the estimator's features
//   EstimateReport coarse = estimator->Estimate(rgb, detection, camera, bank);
//   RefinementReport refined = refiner.Refine(coarse, camera, coarse.hypotheses[0].cam_from_obj);
//
// Each iteration:
//   1. renders the mesh at the current pose with the query camera (flat light, as the templates);
//   2. crops the render with the query's crop transform M_Q, shifted by subdivisions x subdivisions sub-patch
//      offsets, so that a right pose gives crops aligned with the query crop (offsets give sub-patch positions);
//   3. F_ae features of those crops (crops_per_pass per call); each valid query patch is compared with the rendered patches within
//      search_radius patches, and the similarity-weighted mean of their object coordinates (the render's xyz;
//      a soft arg-max, so between the sub-patch positions) gives a 3D point for the query patch centre
//      (when the best cosine similarity is >= min_similarity);
//   4. PnP from the current pose (OpenCV Levenberg-Marquardt, three rounds that drop matches beyond
//      inlier_threshold_px) on these 2D-3D matches gives the next pose.
// It stops after `iterations`, when the pose no longer moves, or when too few matches / inliers remain (the
// last accepted pose is kept).
//
// Verification (render-and-compare, Verify): the mesh rendered at a pose is compared with the query: the IoU of
// its silhouette with the detection mask, the mean F_ae cosine similarity of the query patches with the
// rendered patches at the same place (the render cropped with M_Q), and the share of the query's valid patches
// that the refiner's PnP kept as inliers (for a coarse pose: RANSAC inliers / correspondences). Its score is the
// weighted mean of the three (VerificationOptions), in [0, 1] up to the feature term's sign. The refiner keeps its
// last render (and the F_ae of its unshifted crop): the verification of a coarse pose and the first iteration of
// its refinement share them (the renderer is deterministic, so nothing changes but the time).
//
// Multi-hypothesis refinement (RefineHypotheses): the top `hypotheses` coarse poses are refined, every refined
// pose is verified, and a refinement whose verification score falls below its coarse pose's is rejected
// (the coarse pose is kept: a divergent refinement never replaces a better start); the candidate with the best
// score wins, and that score is the detection's confidence.

#include <memory>
#include <string>
#include <vector>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/mesh/triangle_mesh.h"
#include "gigapose/pipeline/feature_backend.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/render/renderer.h"

namespace gigapose {

struct VerificationOptions {
  double mask_weight = 1.0;      // silhouette IoU with the detection mask
  double feature_weight = 1.0;   // mean F_ae cosine of query vs rendered patches
  double inlier_weight = 1.0;    // refiner (or RANSAC) inliers / valid query patches
  double depth_weight = 1.0;     // with a query depth image: depth agreement (DepthOptions)
  void Check() const;
};

// Optional depth (not in the reference: GigaPose is RGB-only; off unless a depth image is given): after the RGB
// refinement, `icp_iterations` rounds of projective point-to-point ICP move the rendered surface onto the query's
// depth points inside the detection mask (pixel-wise pairs, those within `icp_max_distance` x diameter); and
// verification scores the share of the mask pixels, where both depths exist, that agree within
// `tolerance` x diameter.
struct DepthOptions {
  int icp_iterations = 5;
  double icp_max_distance = 0.1;  // x object diameter
  double tolerance = 0.05;        // x object diameter
  void Check() const;
};

struct RefinementOptions {
  int iterations = 3;                 // render-match-PnP rounds (RefineHypotheses: 0 = verify the coarse poses only)
  int hypotheses = 1;                 // RefineHypotheses: the top coarse hypotheses refined and verified
  int subdivisions = 5;               // sub-patch offsets per axis (1 = the patch grid only)
  int search_radius = 2;              // patches around the query patch searched in the render
  double min_similarity = 0.25;       // cosine similarity of the best candidate of a query patch
  double temperature = 0.02;          // soft arg-max over the candidates: weights exp((s - s_best) / temperature)
  double inlier_threshold_px = 4.0;   // PnP inlier reprojection error, query image pixels
  int min_inliers = 8;                // fewer -> the iteration is rejected and refinement stops
  double converged_mm = 0.05;         // stop when the pose moves less than this (points at the object diameter)
  // Rendered crops cut and sent through F_ae per call (the network splits a call further by its
  // NetworkOptions.batch_size). The results do not depend on it (F_ae is per image: the same refined pose for 1, 5
  // and 25 with the shipped ResNet). With channels-last convolutions (NetworkOptions.channels_last) 5 measured
  // fastest on 2 cores: ~8 ms per crop against ~12 ms one at a time (docs/BENCHMARKS.md "Session 6"; before
  // channels-last, 1 was fastest). A process's first pass of a new size pays oneDNN's kernel creation once.
  int crops_per_pass = 5;
  VerificationOptions verification;
  DepthOptions depth;
  // No refinement and no verification (iterations 0, hypotheses 1): the reference's coarse output.
  static RefinementOptions Off() {
    RefinementOptions o;
    o.iterations = 0;
    return o;
  }
  void Check() const;
};

struct Verification {
  double mask_iou = 0;            // rendered silhouette vs detection mask, full image
  double feature_agreement = 0;   // mean cosine over query patches on the rendered object (0 if none)
  double inlier_ratio = 0;        // inliers / valid query patches
  int rendered_patches = 0;       // query patches that the render covers
  double depth_agreement = -1;    // with a depth image: share of mask pixels within tolerance; -1 = no depth
  double score = 0;               // weighted mean of the terms (the depth term only with a depth image)
  double ms = 0;
  double render_ms = 0, features_ms = 0;  // its stages: the render at the pose, F_ae of its crop
};

struct RefinementIteration {
  int matches = 0;          // query patches with an accepted match
  int inliers = 0;          // PnP inliers among them (reprojection error <= inlier_threshold_px)
  double mean_inlier_error_px = 0;  // their reprojection error at the PnP pose
  bool accepted = false;
  double ms = 0;
  // Its stages: the render at the pose, the shifted crops (and their located patches), F_ae of the crops,
  // matching the query patches, PnP.
  double render_ms = 0, crops_ms = 0, features_ms = 0, match_ms = 0, pnp_ms = 0;
};

struct RefinementReport {
  Rigid3d cam_from_obj;     // the refined pose (the initial one when no iteration was accepted), mm
  bool refined = false;     // at least one iteration was accepted
  std::string stop_reason;  // why it stopped before `iterations` (empty when it ran them all)
  std::vector<RefinementIteration> iterations;
  double total_ms = 0;
};

// One refined hypothesis of RefineHypotheses.
struct RefinedHypothesis {
  int hypothesis = -1;             // index into the coarse report's hypotheses
  Rigid3d coarse_pose, cam_from_obj;  // before and after refinement (equal when rejected or not refined)
  RefinementReport refinement;
  int icp_iterations = 0;          // depth ICP rounds applied (0 without depth)
  Verification coarse_verification, verification;  // of coarse_pose and of cam_from_obj
  bool rejected = false;           // the refined pose scored below the coarse one: cam_from_obj = coarse_pose
};

struct MultiHypothesisReport {
  std::vector<RefinedHypothesis> candidates;  // in coarse order
  int best = -1;                   // index into candidates of the highest verification score, -1 if none
  double total_ms = 0;
  const RefinedHypothesis* Best() const { return best >= 0 ? &candidates[best] : nullptr; }
};

// The full-image mask a refinement is verified against: the detection's mask (non-zero -> 255), or its box filled
// with 255 when it has only a box. H x W CV_8U of `size`.
cv::Mat RefinementMask(const Detection& detection, const cv::Size& size);

// The object's mesh for refinement and pictures: `path` (empty = the bank's mesh_path) loaded with the units the
// bank was onboarded with (mm).
TriangleMesh LoadBankMesh(const TemplateBank& bank, const std::string& path = "");

// Makes the best verified candidate of `refined` (if any) the top pose of `report` (report->hypotheses[0]
// .cam_from_obj), so that a picture drawn from the report shows the final pose; returns it (nullptr if none).
const RefinedHypothesis* AdoptBestRefinement(const MultiHypothesisReport& refined, EstimateReport* report);

class PoseRefiner {
 public:
  // Uploads `mesh` (mm; the object of the bank the coarse estimate used) to a renderer of its own. `backend`
  // must be the one that computed the coarse report's query features; it must outlive the refiner.
  PoseRefiner(const TriangleMesh& mesh, FeatureBackend& backend, const RefinementOptions& options = {});
  ~PoseRefiner();

  // Refines `initial` (cam_from_obj, mm; e.g. coarse.hypotheses[0].cam_from_obj) against the query of `coarse`
  // (its F_ae features, patch mask and M_Q). `camera` is the query camera, with the image size.
  RefinementReport Refine(const EstimateReport& coarse, const CameraIntrinsics& camera, const Rigid3d& initial);

  // Render-and-compare of `pose` against the query of `coarse`; `detection_mask` is the full-image detection mask
  // (CV_8U, non-zero = object); `inliers` the refiner's (or RANSAC's) inlier count at that pose.
  // `depth` (optional): the query's depth image (CV_32F mm, 0 = none), for the depth term.
  Verification Verify(const EstimateReport& coarse, const cv::Mat& detection_mask, const CameraIntrinsics& camera,
                      const Rigid3d& pose, int inliers, const cv::Mat& depth = cv::Mat());

  // Refines and verifies the top options.hypotheses hypotheses of `coarse` (options.iterations each; 0 = verify
  // only) and picks the best (see above). With `depth` (CV_32F mm of the query image), ICP follows the RGB
  // refinement and verification has its depth term. Returns no candidate when the estimate has no hypothesis.
  MultiHypothesisReport RefineHypotheses(const EstimateReport& coarse, const cv::Mat& detection_mask,
                                         const CameraIntrinsics& camera, const cv::Mat& depth = cv::Mat());

  // Projective ICP of the mesh at `pose` onto the depth points inside `mask` (DepthOptions); returns the pose and
  // sets *rounds to the rounds that moved it.
  Rigid3d AlignToDepth(const Rigid3d& pose, const cv::Mat& depth, const cv::Mat& mask, const CameraIntrinsics& camera,
                       int* rounds);
  const RefinementOptions& options() const { return options_; }

 private:
  struct RenderedCrops;
  struct Matches;
  struct PoseRender;
  // The render at `pose` (the last one is kept: Verify of a coarse pose and the first iteration of its refinement
  // share it, and the F_ae features of its unshifted crop).
  PoseRender& RenderAt(const Rigid3d& pose, const CameraIntrinsics& camera);
  // F_ae of the unshifted crop (M_Q = crop_from_image) of `render`, computed once per render.
  const std::vector<float>& CentreFeatures(PoseRender& render, const Eigen::Matrix3d& crop_from_image,
                                           const CropInput& crop);
  RenderedCrops RenderCrops(const EstimateReport& coarse, const CameraIntrinsics& camera, const Rigid3d& pose,
                            RefinementIteration* timing);
  // F_ae of the query crop: coarse.query_ae_features, or, when the estimator did not compute them (crop 0 was not
  // searched: PoseEstimatorOptions::angle_search_keep_crop0), F_ae of coarse.query_crop_rgb / query_crop_mask,
  // computed once per query crop.
  const std::vector<float>& QueryFeatures(const EstimateReport& coarse);
  Matches MatchQueryPatches(const EstimateReport& coarse, const std::vector<float>& query_features,
                            const RenderedCrops& crops) const;
  bool SolvePnp(const Matches& matches, const CameraIntrinsics& camera, const Rigid3d& pose, Rigid3d* next,
                RefinementIteration* step) const;

  FeatureBackend& backend_;
  RefinementOptions options_;
  double diameter_mm_ = 0;
  std::unique_ptr<Renderer> renderer_;
  std::unique_ptr<PoseRender> last_render_;
  std::vector<CropInput> pass_;  // the crops of one F_ae call (their buffers are reused)
  CropInput query_crop_;               // the query crop whose F_ae QueryFeatures computed last, and those features
  std::vector<float> query_features_;
};

}  // namespace gigapose
