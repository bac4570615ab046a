#pragma once

// Object info as BOP's models_info.json (docs/REFERENCE.md §11.1): diameter (the largest
// vertex-to-vertex distance, mm), bounding box (min_x/y/z, size_x/y/z, mm) and the declared
// symmetries (symmetries_discrete: row-major 4x4 with translation in mm; symmetries_continuous:
// axis + offset).

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>

#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose {

struct ContinuousSymmetry {
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // mm
};

struct ModelInfo {
  double diameter = 0;                                   // mm
  Eigen::Vector3d min = Eigen::Vector3d::Zero();         // mm
  Eigen::Vector3d size = Eigen::Vector3d::Zero();        // mm
  std::vector<Eigen::Matrix4d> symmetries_discrete;      // object_from_object, t in mm
  std::vector<ContinuousSymmetry> symmetries_continuous;
};

// Keyed by obj_id. Throws naming the file on a missing file or a malformed entry.
std::map<int, ModelInfo> ReadModelsInfo(const std::string& path);
void WriteModelsInfo(const std::string& path, const std::map<int, ModelInfo>& infos);
// One object's models_info.json entry, as WriteModelsInfo writes it (symmetry keys only when there are any).
nlohmann::json ModelInfoEntry(const ModelInfo& info);

// The largest distance between two vertices (mm), exactly as bop_toolkit misc.calc_pts_diameter
// (float64 arithmetic; -1 for no vertices). Exact branch and bound over k-d leaves: fast for
// 100k+ vertices. Throws on a non-finite vertex.
double MeshDiameter(const std::vector<Eigen::Vector3f>& vertices);
// Diameter and bounding box of a mesh (no symmetries).
ModelInfo ComputeModelInfo(const TriangleMesh& mesh);

}  // namespace gigapose
