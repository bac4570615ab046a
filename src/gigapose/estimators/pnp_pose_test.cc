#include "gigapose/estimators/pnp_pose.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/sim2.h"
#include "gigapose/util/check.h"

namespace gigapose {
namespace {

Eigen::Matrix3d Crop(double s, double cx, double cy) {
  Eigen::Matrix3d m;
  m << s, 0, 112 - s * cx, 0, s, 112 - s * cy, 0, 0, 1;
  return m;
}

// Random object points seen by a template and by a query with known poses. The template depth image holds
// each point's camera z at the pixel containing its projection (0 elsewhere).
struct Scene {
  TemplateDepthView tmpl;
  Rigid3d query_pose;
  Eigen::Matrix3d query_K, query_crop;
  std::vector<Eigen::Vector2d> tpx, qpx;
};

Scene MakeScene(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1), cube(-60, 60);
  Scene s;
  s.tmpl.K = TemplateCamera().K();
  s.tmpl.cam_from_obj = Rigid3d(RandomRotation(u(rng), u(rng), u(rng)), Eigen::Vector3d(0, 0, 400));
  s.tmpl.crop_from_image = Crop(224.0 / 180.0, 320, 240);
  s.tmpl.depth = cv::Mat::zeros(480, 640, CV_32F);
  s.query_K << 1066.778, 0, 312.9869, 0, 1067.487, 241.3109, 0, 0, 1;
  s.query_pose = Rigid3d(RandomRotation(u(rng), u(rng), u(rng)), Eigen::Vector3d(40, -25, 800));
  const CameraIntrinsics kq = CameraIntrinsics::FromK(s.query_K);
  const Eigen::Vector2d qc = kq.Project(s.query_pose.translation);
  s.query_crop = Crop(224.0 / 200.0, qc.x(), qc.y());
  const CameraIntrinsics kt = CameraIntrinsics::FromK(s.tmpl.K);
  while (static_cast<int>(s.tpx.size()) < n) {
    const Eigen::Vector3d x(cube(rng), cube(rng), cube(rng));
    const Eigen::Vector3d xt = s.tmpl.cam_from_obj * x;
    const Eigen::Vector2d pt = kt.Project(xt);
    float& d = s.tmpl.depth.at<float>(static_cast<int>(std::floor(pt.y())), static_cast<int>(std::floor(pt.x())));
    if (d != 0) continue;  // one point per pixel
    d = static_cast<float>(xt.z());
    s.tpx.push_back(ApplyAffine2d(s.tmpl.crop_from_image, pt));
    s.qpx.push_back(ApplyAffine2d(s.query_crop, kq.Project(s.query_pose * x)));
  }
  return s;
}

TEST(PnpPose, ExactRecoveryWithoutNoise) {
  const Scene s = MakeScene(40, 1);
  const PnpReport r = EstimatePosePnpFromPixels(s.tpx, s.qpx, s.tmpl, s.query_crop, s.query_K);
  ASSERT_FALSE(r.failed) << r.reason;
  EXPECT_EQ(r.num_with_depth, 40);
  EXPECT_EQ(r.num_inliers, 40);
  // The depth image stores float32 z: the 3D points carry ~1e-5 mm of rounding.
  EXPECT_LT(GeodesicDistance(r.cam_from_obj.rotation, s.query_pose.rotation), 1e-5);
  EXPECT_LT((r.cam_from_obj.translation - s.query_pose.translation).norm(), 1e-2);
}

TEST(PnpPose, RobustToOutliers) {
  Scene s = MakeScene(60, 2);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> px(0, 224), noise(-0.5, 0.5);
  std::vector<bool> outlier(s.qpx.size(), false);
  for (size_t i = 0; i < s.qpx.size(); ++i) {
    if (i % 3 == 0) {
      Eigen::Vector2d q;
      do q = Eigen::Vector2d(px(rng), px(rng));
      while ((q - s.qpx[i]).norm() < 40);
      s.qpx[i] = q, outlier[i] = true;
    } else {
      s.qpx[i] += Eigen::Vector2d(noise(rng), noise(rng));
    }
  }
  const PnpReport r = EstimatePosePnpFromPixels(s.tpx, s.qpx, s.tmpl, s.query_crop, s.query_K);
  ASSERT_FALSE(r.failed) << r.reason;
  EXPECT_EQ(r.num_inliers, 40);
  for (int i : r.inlier_indices) EXPECT_FALSE(outlier[i]) << i;
  EXPECT_LT(GeodesicDistance(r.cam_from_obj.rotation, s.query_pose.rotation) * 180 / M_PI, 2.0);
  EXPECT_LT((r.cam_from_obj.translation - s.query_pose.translation).norm(), 20.0);
}

TEST(PnpPose, PatchMatchesAndFailures) {
  const Scene s = MakeScene(10, 3);
  // Patch-level API: points whose template pixel has no depth are skipped -> too few -> failed.
  std::vector<PatchMatch> c(2);
  c[0].templ = {1, 1};
  c[0].query = {2, 2};
  c[1].templ = {3, 4};
  c[1].query = {5, 6};
  const PnpReport r = EstimatePosePnp(c, s.tmpl, s.query_crop, s.query_K);
  EXPECT_TRUE(r.failed);
  EXPECT_FALSE(r.reason.empty());
  TemplateDepthView bad = s.tmpl;
  bad.depth = cv::Mat::zeros(4, 4, CV_8U);
  EXPECT_THROW(EstimatePosePnpFromPixels(s.tpx, s.qpx, bad, s.query_crop, s.query_K), Error);
  PnpOptions o;
  o.min_points = 3;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace gigapose
