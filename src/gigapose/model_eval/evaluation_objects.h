#pragma once

// The object sets of the held-out evaluation (model_evaluation.h), loaded with their diameters and symmetries.
//
// A set is named by a spec:
//   "ycbv"        <models_root>/ycbv/<name>/textured.obj (google_16k scans, metres) + models_info.json (obj_id =
//                 the folder's sorted position, ../shared/data/README);
//   "tless"       <models_root>/tless/obj_*.stl (true-size CAD, mm, rendered grey) + models_info.json;
//   "NAME=DIR"    a BOP models folder: DIR/obj_*.ply (mm) + DIR/models_info.json; when that file lists no
//                 symmetry and DIR/../models_eval/models_info.json exists, the symmetries come from there (BOP
//                 evaluates with models_eval). The model frames are kept (BOP symmetries are defined in them).
// ycbv / tless meshes are re-centred on their bounding box. Symmetries: eval/pose_error.h
// GetSymmetryTransformations (discrete + continuous sampled), identity first.
//
// When the set's models_info declares no symmetry for any object (ycbv and tless of ../shared/data), the
// symmetries of each one-colour object (no texture, one vertex or material colour: its appearance is its
// geometry) are found from the geometry (mesh/symmetry_detection.h), as BOP's T-LESS files declare them (every
// T-LESS object is symmetric in BOP's dataset_params). Textured or multi-coloured objects keep none: a texture
// breaks a geometric symmetry (a labelled can), and BOP's YCB-V symmetric list is appearance-aware.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "gigapose/eval/pose_error.h"
#include "gigapose/mesh/symmetry_detection.h"
#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose {

struct EvalObject {
  std::string set, name;
  TriangleMesh mesh;          // mm
  double diameter_mm = 0;
  Eigen::Matrix3Xd points;    // vertices (mm), for MSSD / MSPD
  std::vector<SymmetryTransform> symmetries = {SymmetryTransform()};  // identity first
  // Where they came from: "declared" (models_info / models_eval), "detected" (from the geometry) or "none".
  std::string symmetry_source = "none";
  int num_discrete_symmetries = 0, num_continuous_symmetries = 0;  // besides the identity
};

struct ObjectSetOptions {
  int max_objects = 0;            // 0 = all
  bool detect_symmetries = true;  // for one-colour objects of a set that declares none (see above)
  SymmetryDetectionOptions symmetry_detection;
  void Check() const;
};

struct ObjectSetSpec {
  std::string name;   // the set's name in reports ("ycbv", "tless", "lmo", ...)
  std::string kind;   // "ycbv", "tless" or "bop"
  std::string dir;
};
// Parses a spec (see above); built-in names resolve under models_root. Throws on an empty name or path.
ObjectSetSpec ParseObjectSetSpec(const std::string& spec, const std::string& models_root);

// Loads a set. Throws naming the folder when it is missing or holds no model.
std::vector<EvalObject> LoadObjectSet(const ObjectSetSpec& spec, const ObjectSetOptions& options = {});

// Whether the mesh looks the same wherever its geometry does: no texture, and one vertex colour or one material
// colour over all faces.
bool HasOneColour(const TriangleMesh& mesh);

}  // namespace gigapose
