#pragma once

// Global symmetries of a mesh found from its geometry, for models whose models_info.json declares none (the
// T-LESS CAD models of ../shared/data carry no symmetry field, while BOP evaluates every T-LESS object as
// symmetric: dataset_params.symmetric_obj_ids = all). Output in the models_info.json form (model_info.h), so the
// errors use it as they use declared symmetries (eval/pose_error.h GetSymmetryTransformations).
//
// A rigid transform T is a symmetry when the two-sided Hausdorff distance between the surface S and T(S) is below
//   epsilon = max(tolerance_mm, tolerance_diameter_fraction * diameter),
// measured on area-weighted surface samples (query samples against a denser reference set; the sampling adds at
// most the reference spacing, ~1 mm for a 100 mm object). Candidates are rotations about axes through the surface
// centroid: the principal axes of the surface's second moment and the model frame's x, y, z (CAD frames are
// aligned with the design's axes). Per axis: continuous when every step of 360°/continuous_steps passes, else the
// largest order n <= max_order whose rotations by k·360°/n all pass (k <= n/2: the
// test is two-sided, so k and n - k are the same test). The discrete set is the group the accepted
// rotations generate, each element verified, without elements that only repeat a continuous symmetry.
//
// Geometry only: a textured object whose texture breaks a geometric symmetry (a labelled can) is not symmetric
// in appearance, so callers apply this to one-colour models (model_eval/evaluation_objects.h).

#include <vector>

#include <Eigen/Core>

#include "gigapose/mesh/model_info.h"
#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose {

struct SymmetryDetectionOptions {
  // epsilon = 0.1 d by default: on the 8 LM-O models it finds exactly BOP's declared symmetries (objects 10 and 11,
  // a half turn about z, at 0.061 d and 0.051 d; the nearest other candidate needs 0.112 d); a 15 mm floor would
  // make a 60-90 mm T-LESS part "symmetric" under most rotations (docs/MODEL.md "Symmetries").
  double tolerance_mm = 0.0;
  double tolerance_diameter_fraction = 0.1;
  int max_order = 12;               // discrete orders tested: max_order down to 2
  int continuous_steps = 36;        // a continuous symmetry passes every 10° step
  int query_samples = 3000;         // transformed samples per test
  int reference_samples = 60000;    // the surface they are compared with
  unsigned seed = 1;
  void Check() const;  // throws naming the bad field
};

struct SymmetryDetectionReport {
  double tolerance_mm = 0;                 // epsilon used
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // mm, model frame: the axes pass through it
  int axes_tested = 0;
  int transforms_tested = 0;
};

// The symmetries of `mesh` (model frame, mm; diameter_mm as models_info's). Returns a ModelInfo with only
// symmetries_discrete (row-major 4x4 object_from_object, t in mm, identity excluded) and symmetries_continuous
// (axis, offset = a point on the axis) filled. Throws on a mesh without faces or a non-positive diameter.
ModelInfo DetectSymmetries(const TriangleMesh& mesh, double diameter_mm, const SymmetryDetectionOptions& options = {},
                           SymmetryDetectionReport* report = nullptr);

// Largest sample distance (mm) from T(query samples) to the reference samples, both drawn from `mesh` as
// DetectSymmetries draws them, in both directions (T and its inverse); capped at cap_mm (returned as soon as a
// sample lies farther). Exposed for tests and reports.
double SymmetryDeviationMm(const TriangleMesh& mesh, const Eigen::Matrix4d& object_from_object, double cap_mm,
                           const SymmetryDetectionOptions& options = {});

}  // namespace gigapose
