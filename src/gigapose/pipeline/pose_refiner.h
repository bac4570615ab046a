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
//   3. F_ae features of those crops; each valid query patch is compared with the rendered patches within
//      search_radius patches, and the similarity-weighted mean of their object coordinates (the render's xyz;
//      a soft arg-max, so between the sub-patch positions) gives a 3D point for the query patch centre
//      (when the best cosine similarity is >= min_similarity);
//   4. PnP from the current pose (OpenCV Levenberg-Marquardt, three rounds that drop matches beyond
//      inlier_threshold_px) on these 2D-3D matches gives the next pose.
// It stops after `iterations`, when the pose no longer moves, or when too few matches / inliers remain (the
// last accepted pose is kept).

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

struct RefinementOptions {
  int iterations = 3;                 // render-match-PnP rounds
  int subdivisions = 5;               // sub-patch offsets per axis (1 = the patch grid only)
  int search_radius = 2;              // patches around the query patch searched in the render
  double min_similarity = 0.25;       // cosine similarity of the best candidate of a query patch
  double temperature = 0.02;          // soft arg-max over the candidates: weights exp((s - s_best) / temperature)
  double inlier_threshold_px = 4.0;   // PnP inlier reprojection error, query image pixels
  int min_inliers = 8;                // fewer -> the iteration is rejected and refinement stops
  double converged_mm = 0.05;         // stop when the pose moves less than this (points at the object diameter)
  void Check() const;
};

struct RefinementIteration {
  int matches = 0;          // query patches with an accepted match
  int inliers = 0;          // PnP inliers among them (reprojection error <= inlier_threshold_px)
  double mean_inlier_error_px = 0;  // their reprojection error at the PnP pose
  bool accepted = false;
  double ms = 0;
};

struct RefinementReport {
  Rigid3d cam_from_obj;     // the refined pose (the initial one when no iteration was accepted), mm
  bool refined = false;     // at least one iteration was accepted
  std::string stop_reason;  // why it stopped before `iterations` (empty when it ran them all)
  std::vector<RefinementIteration> iterations;
  double total_ms = 0;
};

class PoseRefiner {
 public:
  // Uploads `mesh` (mm; the object of the bank the coarse estimate used) to a renderer of its own. `backend`
  // must be the one that computed the coarse report's query features; it must outlive the refiner.
  PoseRefiner(const TriangleMesh& mesh, FeatureBackend& backend, const RefinementOptions& options = {});
  ~PoseRefiner();

  // Refines `initial` (cam_from_obj, mm; e.g. coarse.hypotheses[0].cam_from_obj) against the query of `coarse`
  // (its F_ae features, patch mask and M_Q). `camera` is the query camera, with the image size.
  RefinementReport Refine(const EstimateReport& coarse, const CameraIntrinsics& camera, const Rigid3d& initial);

 private:
  FeatureBackend& backend_;
  RefinementOptions options_;
  double diameter_mm_ = 0;
  std::unique_ptr<Renderer> renderer_;
};

}  // namespace gigapose
