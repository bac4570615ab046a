#include "gigapose/mesh/model_info.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <nlohmann/json.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

std::map<int, ModelInfo> ReadModelsInfo(const std::string& path) {
  const nlohmann::json json = ReadJsonFile(path);
  GP_CHECK(json.is_object()) << "'" << path << "' is not a BOP models_info.json (expected an object keyed by obj_id)";
  std::map<int, ModelInfo> infos;
  for (const auto& [key, entry] : json.items()) {
    int obj_id = 0;
    try {
      obj_id = std::stoi(key);
    } catch (const std::exception&) {
      GP_THROW() << "'" << path << "': key '" << key << "' is not an integer obj_id";
    }
    try {
      ModelInfo info;
      info.diameter = entry.at("diameter").get<double>();
      GP_CHECK(info.diameter > 0) << "'" << path << "' obj " << obj_id << ": diameter must be positive, got "
                                  << info.diameter;
      if (entry.contains("min_x")) {
        info.min = {entry.at("min_x").get<double>(), entry.at("min_y").get<double>(), entry.at("min_z").get<double>()};
        info.size = {entry.at("size_x").get<double>(), entry.at("size_y").get<double>(),
                     entry.at("size_z").get<double>()};
      }
      if (entry.contains("symmetries_discrete")) {
        for (const auto& values : entry.at("symmetries_discrete")) {
          GP_CHECK(values.size() == 16) << "'" << path << "' obj " << obj_id
                                        << ": a discrete symmetry needs 16 values, got " << values.size();
          Eigen::Matrix4d m;
          for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = values[i].get<double>();
          info.symmetries_discrete.push_back(m);
        }
      }
      if (entry.contains("symmetries_continuous")) {
        for (const auto& sym : entry.at("symmetries_continuous")) {
          ContinuousSymmetry c;
          for (int i = 0; i < 3; ++i) {
            c.axis[i] = sym.at("axis")[i].get<double>();
            c.offset[i] = sym.at("offset")[i].get<double>();
          }
          info.symmetries_continuous.push_back(c);
        }
      }
      infos[obj_id] = info;
    } catch (const nlohmann::json::exception& e) {
      GP_THROW() << "'" << path << "' obj " << obj_id << ": malformed entry: " << e.what();
    }
  }
  return infos;
}

nlohmann::json ModelInfoEntry(const ModelInfo& info) {
  nlohmann::json entry;
  entry["diameter"] = info.diameter;
  entry["min_x"] = info.min.x();
  entry["min_y"] = info.min.y();
  entry["min_z"] = info.min.z();
  entry["size_x"] = info.size.x();
  entry["size_y"] = info.size.y();
  entry["size_z"] = info.size.z();
  if (!info.symmetries_discrete.empty()) {
    nlohmann::json list = nlohmann::json::array();
    for (const Eigen::Matrix4d& m : info.symmetries_discrete) {
      nlohmann::json values = nlohmann::json::array();
      for (int i = 0; i < 16; ++i) values.push_back(m(i / 4, i % 4));
      list.push_back(values);
    }
    entry["symmetries_discrete"] = list;
  }
  if (!info.symmetries_continuous.empty()) {
    nlohmann::json list = nlohmann::json::array();
    for (const ContinuousSymmetry& c : info.symmetries_continuous) {
      list.push_back({{"axis", {c.axis.x(), c.axis.y(), c.axis.z()}},
                      {"offset", {c.offset.x(), c.offset.y(), c.offset.z()}}});
    }
    entry["symmetries_continuous"] = list;
  }
  return entry;
}

void WriteModelsInfo(const std::string& path, const std::map<int, ModelInfo>& infos) {
  nlohmann::json json = nlohmann::json::object();
  for (const auto& [obj_id, info] : infos) json[std::to_string(obj_id)] = ModelInfoEntry(info);
  WriteJsonFile(path, json);
}

namespace {

// Squared distance exactly as numpy computes it on float64 points: ((dx*dx + dy*dy) + dz*dz).
inline double SquaredDistance(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double dx = a.x() - b.x(), dy = a.y() - b.y(), dz = a.z() - b.z();
  return (dx * dx + dy * dy) + dz * dz;
}

struct Leaf {
  int begin = 0, end = 0;  // range in the reordered point array
  Eigen::Vector3d lo, hi;  // bounding box of its points
};

// k-d split of points[begin, end) into leaves of at most kLeafSize points.
constexpr int kLeafSize = 48;
void BuildLeaves(std::vector<Eigen::Vector3d>& points, int begin, int end, std::vector<Leaf>* leaves) {
  Eigen::Vector3d lo = points[begin], hi = points[begin];
  for (int i = begin + 1; i < end; ++i) {
    lo = lo.cwiseMin(points[i]);
    hi = hi.cwiseMax(points[i]);
  }
  if (end - begin <= kLeafSize) {
    leaves->push_back({begin, end, lo, hi});
    return;
  }
  int axis = 0;
  (hi - lo).maxCoeff(&axis);
  const int mid = begin + (end - begin) / 2;
  std::nth_element(points.begin() + begin, points.begin() + mid, points.begin() + end,
                   [axis](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return a[axis] < b[axis]; });
  BuildLeaves(points, begin, mid, leaves);
  BuildLeaves(points, mid, end, leaves);
}

// An upper bound of the squared distance between any point of box a and any point of box b.
// Every per-axis term is >= the corresponding |p - q| of any pair and the same rounded operations
// are applied in the same order, so (rounding being monotone) the bound is >= SquaredDistance(p, q).
inline double BoxUpperBound(const Leaf& a, const Leaf& b) {
  const double dx = std::max(a.hi.x() - b.lo.x(), b.hi.x() - a.lo.x());
  const double dy = std::max(a.hi.y() - b.lo.y(), b.hi.y() - a.lo.y());
  const double dz = std::max(a.hi.z() - b.lo.z(), b.hi.z() - a.lo.z());
  return (dx * dx + dy * dy) + dz * dz;
}

}  // namespace

double MeshDiameter(const std::vector<Eigen::Vector3f>& vertices) {
  // bop_toolkit misc.calc_pts_diameter: max over pairs of sqrt(sum((p - q)^2)) on float64 points; -1
  // for an empty set. Exact branch and bound: the points are split into k-d leaves; leaf pairs are
  // visited in decreasing order of their box upper bound, and the search stops as soon as that bound
  // cannot beat the best exact pair distance found (every skipped pair is provably no larger).
  if (vertices.empty()) return -1.0;
  std::vector<Eigen::Vector3d> points(vertices.size());
  for (size_t i = 0; i < vertices.size(); ++i) {
    GP_CHECK(vertices[i].allFinite()) << "MeshDiameter: vertex " << i << " is not finite";
    points[i] = vertices[i].cast<double>();
  }
  // Duplicates (split vertices at UV seams, STL corners) cannot change the maximum.
  const auto less = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return a.x() != b.x() ? a.x() < b.x() : a.y() != b.y() ? a.y() < b.y() : a.z() < b.z();
  };
  std::sort(points.begin(), points.end(), less);
  points.erase(std::unique(points.begin(), points.end()), points.end());
  std::vector<Leaf> leaves;
  BuildLeaves(points, 0, static_cast<int>(points.size()), &leaves);

  // Lower bound from a few farthest-point sweeps (exact distances of real pairs).
  double best = 0;
  {
    size_t a = 0;
    for (int sweep = 0; sweep < 4; ++sweep) {
      size_t far = a;
      double far_d = -1;
      for (size_t i = 0; i < points.size(); ++i) {
        const double d = SquaredDistance(points[a], points[i]);
        if (d > far_d) {
          far_d = d;
          far = i;
        }
      }
      best = std::max(best, far_d);
      a = far;
    }
  }
  struct Candidate {
    double bound;
    int a, b;
  };
  std::vector<Candidate> candidates;
  const int num_leaves = static_cast<int>(leaves.size());
  for (int i = 0; i < num_leaves; ++i) {
    for (int j = i; j < num_leaves; ++j) {
      const double bound = BoxUpperBound(leaves[i], leaves[j]);
      if (bound >= best) candidates.push_back({bound, i, j});
    }
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const Candidate& x, const Candidate& y) { return x.bound > y.bound; });
  for (const Candidate& c : candidates) {
    if (c.bound <= best) break;  // no pair in this or any later leaf pair can exceed best
    const Leaf& la = leaves[c.a];
    const Leaf& lb = leaves[c.b];
    for (int i = la.begin; i < la.end; ++i) {
      const Eigen::Vector3d& p = points[i];
      // Upper bound from p to box b (same monotone argument as BoxUpperBound).
      const double dx = std::max(p.x() - lb.lo.x(), lb.hi.x() - p.x());
      const double dy = std::max(p.y() - lb.lo.y(), lb.hi.y() - p.y());
      const double dz = std::max(p.z() - lb.lo.z(), lb.hi.z() - p.z());
      if ((dx * dx + dy * dy) + dz * dz <= best) continue;
      const int j0 = c.a == c.b ? i + 1 : lb.begin;
      for (int j = j0; j < lb.end; ++j) best = std::max(best, SquaredDistance(p, points[j]));
    }
  }
  return std::sqrt(best);
}

ModelInfo ComputeModelInfo(const TriangleMesh& mesh) {
  GP_CHECK(!mesh.vertices.empty()) << "mesh '" << mesh.source_path << "' has no vertices: no model info";
  ModelInfo info;
  info.diameter = MeshDiameter(mesh.vertices);
  Eigen::Vector3d lo = mesh.vertices[0].cast<double>(), hi = lo;
  for (const Eigen::Vector3f& v : mesh.vertices) {
    lo = lo.cwiseMin(v.cast<double>());
    hi = hi.cwiseMax(v.cast<double>());
  }
  info.min = lo;
  info.size = hi - lo;
  return info;
}

}  // namespace gigapose
