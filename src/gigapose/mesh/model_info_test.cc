#include "gigapose/mesh/model_info.h"

#include <gtest/gtest.h>

#include <cmath>
#include <ctime>
#include <random>

#include <nlohmann/json.hpp>

#include "gigapose/mesh/mesh_io.h"
#include "gigapose/mesh/ply_io.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// bop_toolkit misc.calc_pts_diameter, literally: O(n^2) over float64 points.
double BruteForceDiameter(const std::vector<Eigen::Vector3f>& pts) {
  double diameter = -1.0;
  for (size_t i = 0; i < pts.size(); ++i) {
    double max_sq = -1;
    for (size_t j = i; j < pts.size(); ++j) {
      const double dx = double(pts[i].x()) - pts[j].x(), dy = double(pts[i].y()) - pts[j].y(),
                   dz = double(pts[i].z()) - pts[j].z();
      max_sq = std::max(max_sq, (dx * dx + dy * dy) + dz * dz);
    }
    diameter = std::max(diameter, std::sqrt(max_sq));
  }
  return diameter;
}

TEST(MeshDiameter, EqualsBruteForceExactly) {
  std::mt19937 rng(7);
  std::normal_distribution<float> normal(0, 1);
  std::uniform_real_distribution<float> uniform(-50, 50);
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 1 + trial * 97;
    std::vector<Eigen::Vector3f> pts(n);
    for (auto& p : pts) {
      switch (trial % 3) {
        case 0: p = {uniform(rng), uniform(rng), uniform(rng)}; break;  // cube
        case 1: {                                                          // sphere surface: many near-ties
          Eigen::Vector3f d(normal(rng), normal(rng), normal(rng));
          p = 80.0f * d.normalized();
          break;
        }
        default: p = {uniform(rng) * 3, uniform(rng) * 0.01f, 7.0f}; break;  // thin, flat
      }
    }
    EXPECT_EQ(MeshDiameter(pts), BruteForceDiameter(pts)) << "trial " << trial << " n " << n;
  }
  EXPECT_EQ(MeshDiameter({}), -1.0);
  EXPECT_EQ(MeshDiameter({Eigen::Vector3f(1, 2, 3)}), 0.0);
  EXPECT_THROW(MeshDiameter({Eigen::Vector3f(1, 2, 3), Eigen::Vector3f(NAN, 0, 0)}), Error);
  // Duplicates only.
  EXPECT_EQ(MeshDiameter(std::vector<Eigen::Vector3f>(100, Eigen::Vector3f(1, 2, 3))), 0.0);
}

TEST(MeshDiameter, FastOnLargeSphere) {
  // All points on the convex hull: the worst case for hull-based pruning.
  std::mt19937 rng(3);
  std::normal_distribution<float> normal(0, 1);
  std::vector<Eigen::Vector3f> pts(60000);
  for (auto& p : pts) p = 100.0f * Eigen::Vector3f(normal(rng), normal(rng), normal(rng)).normalized();
  // CPU time, not wall time: the test machine's cores are shared.
  const std::clock_t start = std::clock();
  const double d = MeshDiameter(pts);
  const double seconds = double(std::clock() - start) / CLOCKS_PER_SEC;
  EXPECT_GT(d, 199.9);
  EXPECT_LE(d, 200.0 + 1e-4);
  EXPECT_LT(seconds, 2.0);
  std::printf("MeshDiameter of %zu points on a sphere: %.3f s CPU\n", pts.size(), seconds);
  // Exact check against brute force on a subset would be O(n^2) = 3.6e9 here; instead, verify that
  // no vertex has a farther partner than d (n passes of one farthest-point query each on a sample).
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d a = pts[k * 297].cast<double>();
    for (const auto& q : pts) {
      const Eigen::Vector3d b = q.cast<double>();
      const double dx = a.x() - b.x(), dy = a.y() - b.y(), dz = a.z() - b.z();
      ASSERT_LE(std::sqrt((dx * dx + dy * dy) + dz * dz), d);
    }
  }
}

TEST(ModelInfo, FixtureModelsMatchBopToolkitDiameters) {
  const std::string dir = testing::TestDataPath("bop_metrics/models");
  const std::map<int, ModelInfo> expected = ReadModelsInfo(JoinPaths(dir, "models_info.json"));
  ASSERT_FALSE(expected.empty());
  for (const auto& [obj_id, info] : expected) {
    char name[32];
    std::snprintf(name, sizeof(name), "obj_%06d.ply", obj_id);
    const TriangleMesh mesh = ReadPly(JoinPaths(dir, name));
    const ModelInfo computed = ComputeModelInfo(mesh);
    std::printf("%s: diameter %.17g (models_info %.17g)\n", name, computed.diameter, info.diameter);
    EXPECT_NEAR(computed.diameter, info.diameter, 1e-9 * info.diameter) << name;
    EXPECT_LT((computed.min - info.min).cwiseAbs().maxCoeff(), 1e-9) << name;
    EXPECT_LT((computed.size - info.size).cwiseAbs().maxCoeff(), 1e-9) << name;
  }
}

// The repository's LM-O example: the official BOP models/ (ASCII) mesh of object 5 against its models_info entry
// (example.json), within models_info's rounding.
TEST(ModelInfo, LmoModelMatchesModelsInfo) {
  const std::string dir = JoinPaths(testing::SourceDir(), "examples/lmo_obj5");
  const nlohmann::json example = ReadJsonFile(JoinPaths(dir, "example.json"));
  const nlohmann::json& info = example.at("model_info");
  const ModelInfo computed = ComputeModelInfo(LoadMesh(JoinPaths(dir, "obj_000005.ply")));
  EXPECT_NEAR(computed.diameter, info.at("diameter").get<double>(), 1e-3);
  const Eigen::Vector3d min(info.at("min_x").get<double>(), info.at("min_y").get<double>(),
                            info.at("min_z").get<double>());
  const Eigen::Vector3d size(info.at("size_x").get<double>(), info.at("size_y").get<double>(),
                             info.at("size_z").get<double>());
  EXPECT_LT((computed.min - min).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT((computed.size - size).cwiseAbs().maxCoeff(), 1e-3);
}

// Every object of lmo-mini, both model sets: models/ (ASCII) within models_info's rounding, models_eval/ (binary,
// resampled) within 0.2 mm of the same diameter.
TEST(ModelInfo, LmoMiniModelsMatchModelsInfo) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/lmo-mini");
  const std::string root = testing::SharedPath("data/lmo-mini");
  for (const auto& [folder, tolerance] : std::vector<std::pair<std::string, double>>{{"models", 1e-3},
                                                                                      {"models_eval", 0.2}}) {
    const std::map<int, ModelInfo> expected = ReadModelsInfo(JoinPaths(root, folder + "/models_info.json"));
    ASSERT_FALSE(expected.empty()) << folder;
    for (const auto& [obj_id, info] : expected) {
      char name[32];
      std::snprintf(name, sizeof(name), "obj_%06d.ply", obj_id);
      const ModelInfo computed = ComputeModelInfo(LoadMesh(JoinPaths(root, folder + "/" + name)));
      EXPECT_NEAR(computed.diameter, info.diameter, tolerance) << folder << "/" << name;
      if (folder == "models") {
        EXPECT_LT((computed.min - info.min).cwiseAbs().maxCoeff(), 1e-3) << name;
        EXPECT_LT((computed.size - info.size).cwiseAbs().maxCoeff(), 1e-3) << name;
      }
    }
  }
}

}  // namespace
}  // namespace gigapose
