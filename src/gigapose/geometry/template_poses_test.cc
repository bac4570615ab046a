#include <gtest/gtest.h>

#include <set>

#include <nlohmann/json.hpp>

#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/template_poses.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

TEST(Icosphere, VertexCounts) {
  EXPECT_EQ(IcosphereVertices(0).size(), 12u);
  EXPECT_EQ(IcosphereVertices(1).size(), 42u);
  EXPECT_EQ(IcosphereVertices(2).size(), 162u);
  EXPECT_EQ(IcosphereVertices(3).size(), 642u);
  for (int level = 0; level <= 2; ++level) {
    EXPECT_EQ(static_cast<int>(TemplatePoses(level).size()), NumTemplateViews(level));
  }
}

TEST(TemplatePoses, ObjectOriginOnOpticalAxisAt400mm) {
  for (const Rigid3d& pose : TemplatePoses(1)) {
    EXPECT_LT((pose.translation - Eigen::Vector3d(0, 0, 400)).norm(), 1e-12);
    EXPECT_LT((pose.rotation * pose.rotation.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(pose.rotation.determinant(), 1.0, 1e-12);
  }
}

// The 162 object rotations equal the official obj_poses_level1.npy set (order may differ):
// every official pose has one of ours within 1e-6 rad and vice versa (one-to-one).
TEST(TemplatePoses, MatchOfficialLevel1Poses) {
  const nlohmann::json fixture =
      ReadJsonFile(testing::TestDataPath("reference/template_poses_level1.json"));
  const auto& official = fixture["obj_poses_level1_raw"];
  ASSERT_EQ(official.size(), 162u);
  const std::vector<Rigid3d> ours = TemplatePoses(1, 1000.0);
  std::vector<int> used(ours.size(), 0);
  for (const auto& matrix : official) {
    Eigen::Matrix3d r;
    Eigen::Vector3d t;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r(i, j) = matrix[i][j].get<double>();
      t(i) = matrix[i][3].get<double>();
    }
    EXPECT_LT((t - Eigen::Vector3d(0, 0, 1000)).norm(), 1e-3);
    double best = 1e9;
    int best_index = -1;
    for (size_t k = 0; k < ours.size(); ++k) {
      const double d = GeodesicDistance(r, ours[k].rotation);
      if (d < best) {
        best = d;
        best_index = static_cast<int>(k);
      }
    }
    EXPECT_LT(best, 1e-6);
    used[best_index]++;
  }
  for (int count : used) EXPECT_EQ(count, 1);
  // The scaled set used by pose recovery (t = (0, 0, 400) mm).
  const auto& scaled = fixture["template_poses"];
  EXPECT_NEAR(scaled[0][2][3].get<double>(), 400.0, 1e-3);
  EXPECT_NEAR(fixture["translation_scale"].get<double>(), 0.4, 1e-12);
}

TEST(TemplatePoses, NearestTemplateOfATemplateIsItself) {
  const std::vector<Rigid3d> poses = TemplatePoses(1);
  for (int i : {0, 17, 80, 161}) EXPECT_EQ(NearestTemplateIndex(poses, poses[i].rotation), i);
}

// 42 of the 162 level-1 views, farthest first: distinct, every view of the sphere within 25 degrees of one of
// them (the level-0 icosphere, 42 views, covers it within about 20), and no two of them closer than 15 degrees.
TEST(TemplatePoses, FarthestViewsSpreadOverTheSphere) {
  const std::vector<Rigid3d> poses = TemplatePoses(1);
  const std::vector<int> picked = FarthestViews(poses, 42);
  ASSERT_EQ(picked.size(), 42u);
  EXPECT_EQ(picked[0], 0);
  EXPECT_EQ(std::set<int>(picked.begin(), picked.end()).size(), 42u);
  for (const Rigid3d& pose : poses) {
    double nearest = 180;
    for (int i : picked) nearest = std::min(nearest, ViewingAngleDeg(pose.rotation, poses[i].rotation));
    EXPECT_LT(nearest, 25.0);
  }
  for (size_t a = 0; a < picked.size(); ++a) {
    for (size_t b = a + 1; b < picked.size(); ++b) {
      EXPECT_GT(ViewingAngleDeg(poses[picked[a]].rotation, poses[picked[b]].rotation), 15.0) << a << " " << b;
    }
  }
  EXPECT_EQ(FarthestViews(poses, 0).size(), 162u);
  EXPECT_EQ(FarthestViews(poses, 500).size(), 162u);
  EXPECT_EQ(FarthestViews(poses, 500)[161], 161);
}

TEST(TemplatePoses, Level0And2AreSubsetsAndSupersets) {
  const std::vector<Rigid3d> level0 = TemplatePoses(0), level2 = TemplatePoses(2);
  for (const Rigid3d& pose : level0) {
    double best = 1e9;
    for (const Rigid3d& other : level2) best = std::min(best, GeodesicDistance(pose.rotation, other.rotation));
    EXPECT_LT(best, 1e-7);  // acos resolution near 0 is ~2e-8
  }
}

}  // namespace
}  // namespace gigapose

namespace gigapose {
namespace {

TEST(TemplatePoses, ViewingAngleIgnoresInPlaneRotationAndMeasuresOutOfPlane) {
  const std::vector<Rigid3d> poses = TemplatePoses(1);
  const Eigen::Matrix3d& r = poses[7].rotation;
  EXPECT_NEAR(ViewingAngleDeg(r, r), 0.0, 1e-6);
  // An in-plane rotation (about the camera z axis) keeps the viewing direction.
  const Eigen::Matrix3d inplane = Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_NEAR(ViewingAngleDeg(inplane * r, r), 0.0, 1e-6);
  // A 30 degree rotation about the camera x axis tilts it by 30 degrees; the opposite view is 180.
  const Eigen::Matrix3d tilt = Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_NEAR(ViewingAngleDeg(tilt * r, r), 30.0, 1e-6);
  const Eigen::Matrix3d flip = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_NEAR(ViewingAngleDeg(flip * r, r), 180.0, 1e-6);
  // Consistent with NearestTemplateIndex: the nearest template has the smallest viewing angle.
  const int nearest = NearestTemplateIndex(poses, tilt * r);
  for (const Rigid3d& p : poses) {
    EXPECT_LE(ViewingAngleDeg(poses[nearest].rotation, tilt * r), ViewingAngleDeg(p.rotation, tilt * r) + 1e-9);
  }
}

}  // namespace
}  // namespace gigapose
