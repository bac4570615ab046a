#include "gigapose/estimators/pose_recovery.h"

#include <gtest/gtest.h>

#include "gigapose/estimators/coarse_pose.h"
#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/sim2.h"
#include "gigapose/nn/pt_fixture.h"
#include "gigapose/util/check.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

Eigen::Matrix3d Mat3(const std::vector<float>& v, size_t index) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = v[index * 9 + i];
  return m;
}

Rigid3d Pose4(const std::vector<float>& v, size_t index) {
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = v[index * 16 + i];
  return Rigid3d::FromMatrix(m);
}

struct Fixture {
  PtFixture fx = PtFixture::Load(testing::SharedDir() + "/fixtures/reference/ransac_pose.pt");
  std::vector<float> tK = fx.Get("in.template_K").AsFloat(), tMs = fx.Get("in.template_Ms").AsFloat(),
                     tposes = fx.Get("in.template_poses").AsFloat(), qK = fx.Get("in.tar_K").AsFloat(),
                     qM = fx.Get("in.tar_M").AsFloat(), pred = fx.Get("pose.pred_poses").AsFloat(),
                     final_R = fx.Get("pose.final_R").AsFloat(), final_t = fx.Get("pose.final_t").AsFloat(),
                     sorted_M = fx.Get("sorted.M").AsFloat();
  std::vector<int64_t> labels = fx.Get("in.tar_label").AsInt64(), sorted_ids = fx.Get("sorted.id_src").AsInt64();
  int num_views = static_cast<int>(fx.Get("in.template_poses").shape[1]);
};

void ExpectPose(const Rigid3d& p, const std::vector<float>& pred, size_t index) {
  const Rigid3d ref = Pose4(pred, index);
  EXPECT_LT((p.rotation - ref.rotation).cwiseAbs().maxCoeff(), 1e-5) << "candidate " << index;
  EXPECT_LT((p.translation - ref.translation).cwiseAbs().maxCoeff(), 1e-3) << "candidate " << index;
}

TEST(PoseRecovery, ParityWithReferenceFixture) {
  Fixture f;
  for (int b = 0; b < 2; ++b) {
    const int obj = static_cast<int>(f.labels[b] - 1);
    for (int k = 0; k < 5; ++k) {
      const int view = static_cast<int>(f.sorted_ids[b * 5 + k]);
      const size_t tv = static_cast<size_t>(obj) * f.num_views + view;
      const PoseRecoveryReport r = RecoverPoseFromSimilarity(Mat3(f.sorted_M, b * 5 + k), Pose4(f.tposes, tv),
                                                             Mat3(f.tMs, tv), Mat3(f.tK, obj), Mat3(f.qM, b),
                                                             Mat3(f.qK, b));
      ExpectPose(r.cam_from_obj, f.pred, b * 5 + k);
      EXPECT_NEAR(r.template_center.x(), 320.0, 1e-9);
      EXPECT_NEAR(r.template_center.y(), 240.0, 1e-9);
      if (k == 0) {
        for (int i = 0; i < 9; ++i) EXPECT_NEAR(r.cam_from_obj.rotation(i / 3, i % 3), f.final_R[b * 9 + i], 1e-5);
        for (int i = 0; i < 3; ++i) EXPECT_NEAR(r.cam_from_obj.translation(i), f.final_t[b * 3 + i], 1e-3);
      }
    }
  }
}

TEST(CoarsePose, EndToEndParityWithReferenceFixture) {
  Fixture f;
  const auto src = f.fx.Get("in.src_pts").AsInt64(), tar = f.fx.Get("in.tar_pts").AsInt64();
  const auto id_src = f.fx.Get("in.id_src").AsInt64();
  const auto scale = f.fx.Get("in.relScale").AsFloat(), inplane = f.fx.Get("in.relInplane").AsFloat();
  const auto sorted_scores = f.fx.Get("sorted.scores").AsFloat();
  for (int b = 0; b < 2; ++b) {
    const int obj = static_cast<int>(f.labels[b] - 1);
    TemplateSetGeometry tset;
    tset.K = Mat3(f.tK, obj);
    for (int v = 0; v < f.num_views; ++v) {
      tset.cam_from_obj.push_back(Pose4(f.tposes, static_cast<size_t>(obj) * f.num_views + v));
      tset.crop_from_image.push_back(Mat3(f.tMs, static_cast<size_t>(obj) * f.num_views + v));
    }
    std::vector<CoarseCandidate> cands;
    for (int k = 0; k < 5; ++k) {
      RetrievalCandidate rc;
      rc.template_id = static_cast<int>(id_src[b * 5 + k]);
      const size_t base = (static_cast<size_t>(b) * 5 + k) * 256;
      for (size_t i = 0; i < 512; ++i) {
        rc.template_pts.push_back(static_cast<int>(src[2 * base + i]));
        rc.query_pts.push_back(static_cast<int>(tar[2 * base + i]));
      }
      cands.push_back(MakeCoarseCandidate(rc, std::vector<float>(scale.begin() + base, scale.begin() + base + 256),
                                          std::vector<float>(inplane.begin() + 2 * base,
                                                             inplane.begin() + 2 * base + 512)));
    }
    const CoarsePoseReport rep = EstimateCoarsePose(cands, tset, Mat3(f.qM, b), Mat3(f.qK, b));
    ASSERT_EQ(rep.hypotheses.size(), 5u);
    for (int k = 0; k < 5; ++k) {
      EXPECT_EQ(rep.hypotheses[k].template_id, f.sorted_ids[b * 5 + k]);
      EXPECT_NEAR(rep.hypotheses[k].score, sorted_scores[b * 5 + k], 1e-7);
      ExpectPose(rep.hypotheses[k].cam_from_obj, f.pred, b * 5 + k);
    }
    // The ablation variants run through the same entry point: Kabsch gives sorted, valid hypotheses;
    // kPnp without template depth is a clear error.
    CoarsePoseOptions kabsch;
    kabsch.ransac.method = CorrespondenceMethod::kTwoCorrespondenceKabsch;
    const CoarsePoseReport rk = EstimateCoarsePose(cands, tset, Mat3(f.qM, b), Mat3(f.qK, b), kabsch);
    ASSERT_EQ(rk.hypotheses.size(), 5u);
    for (int k = 0; k < 5; ++k) {
      EXPECT_GT(rk.hypotheses[k].num_inliers, 10);
      EXPECT_GT(rk.hypotheses[k].cam_from_obj.translation.z(), 0);
      if (k > 0) {
        EXPECT_GE(rk.hypotheses[k - 1].score, rk.hypotheses[k].score);
      }
    }
    CoarsePoseOptions pnp;
    pnp.ransac.method = CorrespondenceMethod::kPnp;
    EXPECT_THROW(EstimateCoarsePose(cands, tset, Mat3(f.qM, b), Mat3(f.qK, b), pnp), Error);
  }
}

TEST(PoseRecovery, IdentitySimilarityWithSameCropsKeepsTemplatePoseUpToFocal) {
  const Rigid3d tpose(RotationZ(0.3), Eigen::Vector3d(0, 0, 400));
  const Eigen::Matrix3d K = TemplateCamera().K();
  Eigen::Matrix3d crop;
  crop << 1.12, 0, 112 - 1.12 * 320, 0, 1.12, 112 - 1.12 * 240, 0, 0, 1;
  const auto r = RecoverPoseFromSimilarity(Eigen::Matrix3d::Identity(), tpose, crop, K, crop, K);
  EXPECT_LT((r.cam_from_obj.rotation - tpose.rotation).norm(), 1e-12);
  EXPECT_LT((r.cam_from_obj.translation - tpose.translation).norm(), 1e-9);
  // A 2x larger object image at the same crop means half the depth.
  Eigen::Matrix3d m = MakeSimilarity2d(2.0, 1.0, 0.0, Eigen::Vector2d(-112, -112));
  const auto r2 = RecoverPoseFromSimilarity(m, tpose, crop, K, crop, K);
  EXPECT_NEAR(r2.cam_from_obj.translation.z(), 200.0, 1e-9);
  Eigen::Matrix3d not_crop = crop;
  not_crop(0, 1) = 0.1;
  EXPECT_THROW(RecoverPoseFromSimilarity(Eigen::Matrix3d::Identity(), tpose, crop, K, not_crop, K), Error);
}

}  // namespace
}  // namespace gigapose
