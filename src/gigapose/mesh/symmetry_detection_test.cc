#include "gigapose/mesh/symmetry_detection.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include <Eigen/Geometry>

#include "gigapose/mesh/mesh_io.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// Tight tolerances for exact test shapes (the defaults are for CAD models, ~1 mm of sampling noise).
SymmetryDetectionOptions Tight(double mm) {
  SymmetryDetectionOptions options;
  options.tolerance_mm = mm;
  options.tolerance_diameter_fraction = 0;
  return options;
}

double AngleDeg(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1) / 2, -1.0, 1.0)) * 180.0 / M_PI;
}

Eigen::Vector3d AxisOf(const Eigen::Matrix4d& T) {
  return Eigen::AngleAxisd(Eigen::Matrix3d(T.topLeftCorner<3, 3>())).axis();
}

// A closed cylinder along z (radius r, height h, n segments), centred at the origin.
TriangleMesh MakeCylinder(float r, float h, int n) {
  TriangleMesh mesh;
  for (int i = 0; i < n; ++i) {
    const float a = 2 * static_cast<float>(M_PI) * i / n;
    mesh.vertices.emplace_back(r * std::cos(a), r * std::sin(a), -h / 2);
    mesh.vertices.emplace_back(r * std::cos(a), r * std::sin(a), h / 2);
  }
  const int bottom = static_cast<int>(mesh.vertices.size());
  mesh.vertices.emplace_back(0, 0, -h / 2);
  mesh.vertices.emplace_back(0, 0, h / 2);
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    mesh.faces.emplace_back(2 * i, 2 * j, 2 * j + 1);
    mesh.faces.emplace_back(2 * i, 2 * j + 1, 2 * i + 1);
    mesh.faces.emplace_back(bottom, 2 * j, 2 * i);
    mesh.faces.emplace_back(bottom + 1, 2 * i + 1, 2 * j + 1);
  }
  return mesh;
}

TriangleMesh Merge(TriangleMesh a, const TriangleMesh& b, const Eigen::Vector3f& offset) {
  const int base = static_cast<int>(a.vertices.size());
  for (const Eigen::Vector3f& v : b.vertices) a.vertices.push_back(v + offset);
  for (const Eigen::Vector3i& f : b.faces) a.faces.push_back(f + Eigen::Vector3i::Constant(base));
  a.normals.clear();
  a.colors.clear();
  return a;
}

TEST(DetectSymmetries, BoxOfThreeSizesHasTheThreeHalfTurns) {
  const TriangleMesh box = MakeBoxMesh(Eigen::Vector3f(40, 60, 100));
  const ModelInfo found = DetectSymmetries(box, 124.1, Tight(2));
  EXPECT_TRUE(found.symmetries_continuous.empty());
  ASSERT_EQ(found.symmetries_discrete.size(), 3u);
  std::set<int> axes;
  for (const Eigen::Matrix4d& T : found.symmetries_discrete) {
    EXPECT_NEAR(AngleDeg(T.topLeftCorner<3, 3>()), 180.0, 1e-6);
    EXPECT_LT((T.topRightCorner<3, 1>().norm()), 0.5);  // the box is centred: the axes pass through the origin
    const Eigen::Vector3d axis = AxisOf(T).cwiseAbs();
    int dominant;
    EXPECT_GT(axis.maxCoeff(&dominant), 0.999);
    axes.insert(dominant);
  }
  EXPECT_EQ(axes, (std::set<int>{0, 1, 2}));
}

TEST(DetectSymmetries, CubeHasItsTwentyThreeRotations) {
  const ModelInfo found = DetectSymmetries(MakeBoxMesh(Eigen::Vector3f(50, 50, 50)), 86.6, Tight(2));
  EXPECT_TRUE(found.symmetries_continuous.empty());
  EXPECT_EQ(found.symmetries_discrete.size(), 23u);  // the octahedral group, identity excluded
}

TEST(DetectSymmetries, CylinderIsContinuousAboutItsAxisWithOneFlip) {
  const TriangleMesh cylinder = MakeCylinder(20, 70, 256);
  const ModelInfo found = DetectSymmetries(cylinder, 80.6, Tight(1.5));
  ASSERT_EQ(found.symmetries_continuous.size(), 1u);
  EXPECT_GT(std::abs(found.symmetries_continuous[0].axis.z()), 0.9999);
  EXPECT_LT(found.symmetries_continuous[0].offset.norm(), 0.5);
  // The flip of the two ends; every other half turn is that flip composed with a rotation about z.
  ASSERT_EQ(found.symmetries_discrete.size(), 1u);
  EXPECT_NEAR(AngleDeg(found.symmetries_discrete[0].topLeftCorner<3, 3>()), 180.0, 1e-6);
  EXPECT_LT(std::abs(AxisOf(found.symmetries_discrete[0]).z()), 1e-6);
}

TEST(DetectSymmetries, OffCentreFeatureBreaksTheSymmetry) {
  // A 40 x 60 x 100 box with a 20 mm cube stuck on one +x face corner: no rotation maps it onto itself.
  const TriangleMesh shape = Merge(MakeBoxMesh(Eigen::Vector3f(40, 60, 100)), MakeBoxMesh(Eigen::Vector3f(20, 20, 20)),
                                   Eigen::Vector3f(30, 15, 30));
  const ModelInfo found = DetectSymmetries(shape, 130, Tight(2));
  EXPECT_TRUE(found.symmetries_discrete.empty());
  EXPECT_TRUE(found.symmetries_continuous.empty());
  // The half turn about z moves the feature 30 mm: its deviation is far above the tolerance, the cap is returned.
  Eigen::Matrix4d half_turn = Eigen::Matrix4d::Identity();
  half_turn.topLeftCorner<3, 3>() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_DOUBLE_EQ(SymmetryDeviationMm(shape, half_turn, 5.0, Tight(5)), 5.0);
  EXPECT_LT(SymmetryDeviationMm(shape, Eigen::Matrix4d::Identity(), 5.0, Tight(5)), 2.0);
}

TEST(DetectSymmetries, ToleranceIsTheLargerOfMillimetresAndDiameterFraction) {
  SymmetryDetectionReport report;
  SymmetryDetectionOptions options;  // default: 0.1 d
  options.reference_samples = 5000;  // the tolerance is what is tested here, not the symmetries found
  options.query_samples = 300;
  DetectSymmetries(MakeBoxMesh(Eigen::Vector3f(40, 60, 100)), 124.1, options, &report);
  EXPECT_NEAR(report.tolerance_mm, 12.41, 1e-9);
  options.tolerance_mm = 15;
  DetectSymmetries(MakeBoxMesh(Eigen::Vector3f(40, 60, 100)), 124.1, options, &report);
  EXPECT_DOUBLE_EQ(report.tolerance_mm, 15.0);
  DetectSymmetries(MakeBoxMesh(Eigen::Vector3f(100, 150, 250)), 310.2, options, &report);
  EXPECT_NEAR(report.tolerance_mm, 31.02, 1e-9);
  EXPECT_GE(report.axes_tested, 3);
  EXPECT_GT(report.transforms_tested, 0);
}

// The calibration of the default tolerance against the only official symmetries at hand: BOP's LM-O models_eval
// declares a half turn about z for the egg box (10) and the glue (11) and nothing for the other six objects.
TEST(DetectSymmetries, FindsExactlyTheDeclaredSymmetriesOfLmo) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/lmo-mini/models_eval/models_info.json");
  const std::map<int, ModelInfo> declared =
      ReadModelsInfo(testing::SharedPath("data/lmo-mini/models_eval/models_info.json"));
  MeshLoadOptions load;
  load.load_textures = false;
  for (int obj_id : {1, 5, 6, 8, 9, 10, 11, 12}) {
    char name[32];
    std::snprintf(name, sizeof(name), "obj_%06d.ply", obj_id);
    const TriangleMesh mesh = LoadMesh(JoinPaths(testing::SharedPath("data/lmo-mini/models"), name), load);
    const ModelInfo& official = declared.at(obj_id);
    const ModelInfo found = DetectSymmetries(mesh, official.diameter);
    EXPECT_TRUE(found.symmetries_continuous.empty()) << obj_id;
    ASSERT_EQ(found.symmetries_discrete.size(), official.symmetries_discrete.size()) << obj_id;
    for (size_t i = 0; i < found.symmetries_discrete.size(); ++i) {
      const Eigen::Matrix4d& a = found.symmetries_discrete[i];
      const Eigen::Matrix4d& b = official.symmetries_discrete[i];
      EXPECT_LT(AngleDeg(a.topLeftCorner<3, 3>().transpose() * b.topLeftCorner<3, 3>()), 3.0) << obj_id;
      // The two transforms move no vertex apart by more than 3 % of the diameter (their MSSD).
      double farthest = 0;
      for (const Eigen::Vector3f& v : mesh.vertices) {
        const Eigen::Vector4d x(v.x(), v.y(), v.z(), 1.0);
        farthest = std::max(farthest, (a * x - b * x).norm());
      }
      EXPECT_LT(farthest, 0.03 * official.diameter) << obj_id;
    }
  }
}

TEST(DetectSymmetries, BadInputIsRefusedNamingTheValue) {
  SymmetryDetectionOptions options;
  options.max_order = 1;
  EXPECT_THAT([&] { options.Check(); }, ::testing::ThrowsMessage<Error>(::testing::HasSubstr("max_order")));
  options = SymmetryDetectionOptions();
  options.tolerance_mm = 0;
  options.tolerance_diameter_fraction = 0;
  EXPECT_THAT([&] { options.Check(); }, ::testing::ThrowsMessage<Error>(::testing::HasSubstr("both 0")));
  TriangleMesh no_faces;
  no_faces.vertices.emplace_back(0, 0, 0);
  no_faces.source_path = "empty.ply";
  EXPECT_THAT([&] { DetectSymmetries(no_faces, 10); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("empty.ply")));
  EXPECT_THAT([&] { DetectSymmetries(MakeBoxMesh(Eigen::Vector3f(1, 1, 1)), -3); },
              ::testing::ThrowsMessage<Error>(::testing::HasSubstr("-3")));
}

}  // namespace
}  // namespace gigapose
