#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/sim2.h"
#include "gigapose/util/check.h"

namespace gigapose {
namespace {

Eigen::Matrix3d TestRotation(int seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  return RandomRotation(u(rng), u(rng), u(rng));
}

TEST(Rigid3d, InverseAndComposition) {
  const Rigid3d b_from_a(TestRotation(1), Eigen::Vector3d(10, -20, 400));
  const Rigid3d c_from_b(TestRotation(2), Eigen::Vector3d(-5, 3, 7));
  const Eigen::Vector3d x_in_a(1, 2, 3);
  const Eigen::Vector3d x_in_b = b_from_a * x_in_a;
  EXPECT_LT((b_from_a.Inverse() * x_in_b - x_in_a).norm(), 1e-9);
  EXPECT_LT(((c_from_b * b_from_a) * x_in_a - c_from_b * x_in_b).norm(), 1e-9);
  EXPECT_LT((Rigid3d::FromMatrix(b_from_a.ToMatrix()).translation - b_from_a.translation).norm(), 1e-12);
}

TEST(Rigid3d, FromBopRowMajor) {
  const double r[9] = {0, -1, 0, 1, 0, 0, 0, 0, 1};
  const double t[3] = {1, 2, 3};
  const Rigid3d pose = RigidFromBop(r, t);
  EXPECT_EQ(pose.rotation(0, 1), -1);
  EXPECT_EQ(pose.rotation(1, 0), 1);
  EXPECT_EQ(pose.translation.z(), 3);
}

TEST(Camera, ProjectUnprojectRoundTrip) {
  const CameraIntrinsics camera(572.4114, 573.57043, 325.2611, 242.04899, 640, 480);
  const Eigen::Vector3d x(30, -40, 700);
  const Eigen::Vector2d uv = camera.Project(x);
  EXPECT_NEAR(uv.x(), 572.4114 * 30 / 700 + 325.2611, 1e-9);
  EXPECT_LT((camera.Unproject(uv, 700) - x).norm(), 1e-9);
  EXPECT_LT((CameraIntrinsics::FromK(camera.K()).K() - camera.K()).norm(), 1e-12);
}

TEST(Camera, CheckRejectsNonPositiveFocal) {
  CameraIntrinsics camera(0, 500, 320, 240);
  try {
    camera.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("fx must be positive, got 0"), std::string::npos) << e.what();
  }
  EXPECT_THROW(CameraIntrinsics(500, -1, 320, 240).Check(), Error);
  EXPECT_NO_THROW(TemplateCamera().Check());
}

TEST(Rotation, GeodesicAndAxisAngle) {
  const Eigen::Matrix3d a = TestRotation(3);
  const Eigen::Vector3d delta(0.1, -0.2, 0.3);
  const Eigen::Matrix3d b = a * AxisAngleToRotation(delta);
  EXPECT_NEAR(GeodesicDistance(a, b), delta.norm(), 1e-9);
  EXPECT_NEAR(GeodesicDistance(a, a), 0.0, 1e-7);
  EXPECT_LT((RotationToAxisAngle(AxisAngleToRotation(delta)) - delta).norm(), 1e-9);
  const Eigen::Matrix3d noisy = a + 1e-3 * Eigen::Matrix3d::Ones();
  const Eigen::Matrix3d fixed = OrthonormalizeRotation(noisy);
  EXPECT_LT((fixed * fixed.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(fixed.determinant(), 1.0, 1e-12);
}

TEST(Rotation, InplaneAngleRecoversRz) {
  const Eigen::Matrix3d r_template = TestRotation(4);
  for (double angle : {0.3, 1.7, 3.5, 5.9}) {
    const Eigen::Matrix3d r_query = RotationZ(angle) * r_template;
    EXPECT_NEAR(InplaneAngleZxy(r_query, r_template), angle, 1e-9);
  }
}

TEST(Sim2, ComposeInvertCrop) {
  Eigen::Matrix3d crop;
  crop << 0.5, 0, 10, 0, 0.5, -4, 0, 0, 1;
  const Eigen::Matrix3d inv = InverseCropTransform(crop);
  EXPECT_LT((inv * crop - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  const Eigen::Matrix3d sim = MakeSimilarity2d(2.0, std::cos(0.4), std::sin(0.4), Eigen::Vector2d(3, 4));
  EXPECT_NEAR(SimilarityScale(sim), 2.0, 1e-12);
  EXPECT_NEAR(SimilarityAngle(sim), 0.4, 1e-12);
  EXPECT_LT((ApplyAffine2d(sim, Eigen::Vector2d(0, 0)) - Eigen::Vector2d(3, 4)).norm(), 1e-12);
  Eigen::Matrix3d rotated = crop;
  rotated(0, 1) = 0.1;
  EXPECT_THROW(InverseCropTransform(rotated), Error);
}

}  // namespace
}  // namespace gigapose
