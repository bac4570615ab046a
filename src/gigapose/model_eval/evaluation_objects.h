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
// ycbv / tless meshes are re-centred on their bounding box (their models_info has no symmetry). Symmetries:
// eval/pose_error.h GetSymmetryTransformations (discrete + continuous sampled), identity first.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "gigapose/eval/pose_error.h"
#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose {

struct EvalObject {
  std::string set, name;
  TriangleMesh mesh;          // mm
  double diameter_mm = 0;
  Eigen::Matrix3Xd points;    // vertices (mm), for MSSD / MSPD
  std::vector<SymmetryTransform> symmetries = {SymmetryTransform()};  // identity first
};

struct ObjectSetSpec {
  std::string name;   // the set's name in reports ("ycbv", "tless", "lmo", ...)
  std::string kind;   // "ycbv", "tless" or "bop"
  std::string dir;
};
// Parses a spec (see above); built-in names resolve under models_root. Throws on an empty name or path.
ObjectSetSpec ParseObjectSetSpec(const std::string& spec, const std::string& models_root);

// Loads a set, at most max_objects (0 = all). Throws naming the folder when it is missing or holds no model.
std::vector<EvalObject> LoadObjectSet(const ObjectSetSpec& spec, int max_objects = 0);

}  // namespace gigapose
