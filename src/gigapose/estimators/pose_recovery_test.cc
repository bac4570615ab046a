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

// testdata/reference/ransac_pose.pt: a byte-for-byte copy of the official fixture (testdata/README.md).
struct Fixture {
  PtFixture fx = PtFixture::Load(testing::TestDataPath("reference/ransac_pose.pt"));
  std::vector<float> tK = fx.Get("in.template_K").AsFloat(), tMs = fx.Get("in.template_Ms").AsFloat(),
                     tposes = fx.Get("in.template_poses").AsFloat(), qK = fx.Get("in.tar_K").AsFloat(),
                     qM = fx.Get("in.tar_M").AsFloat(), pred = fx.Get("pose.pred_poses").AsFloat(),
                     final_R = fx.Get("pose.final_R").AsFloat(), final_t = fx.Get("pose.final_t").AsFloat(),
                     sorted_M = fx.Get("sorted.M").AsFloat();
  std::vector<int64_t> labels = fx.Get("in.tar_label").AsInt64(), sorted_ids = fx.Get("sorted.id_src").AsInt64();
  int num_views = static_cast<int>(fx.Get("in.template_poses").shape[1]);
  // Detections x candidates x correspondence slots.
  int B = static_cast<int>(fx.Get("in.src_pts").shape[0]);
  int K = static_cast<int>(fx.Get("in.src_pts").shape[1]);
  int S = static_cast<int>(fx.Get("in.src_pts").shape[2]);
};

// The template object centre in pixels, K_T t_T / z (the template boxes are centred on it).
Eigen::Vector2d TemplateCentre(const Fixture& f, int obj, size_t tv) {
  const Eigen::Vector3d c = Mat3(f.tK, obj) * Pose4(f.tposes, tv).translation;
  return c.head<2>() / c.z();
}

void ExpectPose(const Rigid3d& p, const std::vector<float>& pred, size_t index) {
  const Rigid3d ref = Pose4(pred, index);
  EXPECT_LT((p.rotation - ref.rotation).cwiseAbs().maxCoeff(), 1e-5) << "candidate " << index;
  EXPECT_LT((p.translation - ref.translation).cwiseAbs().maxCoeff(), 1e-3) << "candidate " << index;
}

TEST(PoseRecovery, ParityWithReferenceFixture) {
  Fixture f;
  ASSERT_EQ(f.fx.Get("pose.pred_poses").shape, (std::vector<int64_t>{f.B, f.K, 4, 4}));
  for (int b = 0; b < f.B; ++b) {
    SCOPED_TRACE("detection " + std::to_string(b));
    const int obj = static_cast<int>(f.labels[b] - 1);
    for (int k = 0; k < f.K; ++k) {
      const int view = static_cast<int>(f.sorted_ids[b * f.K + k]);
      const size_t tv = static_cast<size_t>(obj) * f.num_views + view;
      const PoseRecoveryReport r = RecoverPoseFromSimilarity(Mat3(f.sorted_M, b * f.K + k), Pose4(f.tposes, tv),
                                                             Mat3(f.tMs, tv), Mat3(f.tK, obj), Mat3(f.qM, b),
                                                             Mat3(f.qK, b));
      ExpectPose(r.cam_from_obj, f.pred, b * f.K + k);
      const Eigen::Vector2d centre = TemplateCentre(f, obj, tv);
      EXPECT_NEAR(r.template_center.x(), centre.x(), 1e-6);
      EXPECT_NEAR(r.template_center.y(), centre.y(), 1e-6);
      if (k == 0) {  // the candidate GigaPose keeps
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
  const int S = f.S;
  for (int b = 0; b < f.B; ++b) {
    SCOPED_TRACE("detection " + std::to_string(b));
    const int obj = static_cast<int>(f.labels[b] - 1);
    TemplateSetGeometry tset;
    tset.K = Mat3(f.tK, obj);
    for (int v = 0; v < f.num_views; ++v) {
      tset.cam_from_obj.push_back(Pose4(f.tposes, static_cast<size_t>(obj) * f.num_views + v));
      tset.crop_from_image.push_back(Mat3(f.tMs, static_cast<size_t>(obj) * f.num_views + v));
    }
    std::vector<CoarseCandidate> cands;
    for (int k = 0; k < f.K; ++k) {
      CoarseCandidate candidate;
      candidate.template_id = static_cast<int>(id_src[b * f.K + k]);
      const size_t base = (static_cast<size_t>(b) * f.K + k) * S;
      for (int i = 0; i < S; ++i) {  // the slots that are not the official (-1, -1) empty ones, in slot order
        const size_t j = base + i;
        if (src[2 * j] == -1) continue;
        PatchMatch m;
        m.templ = {static_cast<int>(src[2 * j]), static_cast<int>(src[2 * j + 1])};
        m.query = {static_cast<int>(tar[2 * j]), static_cast<int>(tar[2 * j + 1])};
        m.scale = scale[j];
        m.cos = inplane[2 * j];
        m.sin = inplane[2 * j + 1];
        candidate.matches.push_back(m);
      }
      cands.push_back(std::move(candidate));
    }
    const CoarsePoseReport rep = EstimateCoarsePose(cands, tset, Mat3(f.qM, b), Mat3(f.qK, b));
    ASSERT_EQ(static_cast<int>(rep.hypotheses.size()), f.K);
    for (int k = 0; k < f.K; ++k) {
      EXPECT_EQ(rep.hypotheses[k].template_id, f.sorted_ids[b * f.K + k]);
      EXPECT_NEAR(rep.hypotheses[k].score, sorted_scores[b * f.K + k], 1e-7);
      ExpectPose(rep.hypotheses[k].cam_from_obj, f.pred, b * f.K + k);
    }
    // The ablation variants run through the same entry point: Kabsch gives sorted, valid hypotheses;
    // kPnp without template depth is a clear error.
    CoarsePoseOptions kabsch;
    kabsch.ransac.method = CorrespondenceMethod::kTwoCorrespondenceKabsch;
    const CoarsePoseReport rk = EstimateCoarsePose(cands, tset, Mat3(f.qM, b), Mat3(f.qK, b), kabsch);
    ASSERT_EQ(static_cast<int>(rk.hypotheses.size()), f.K);
    for (int k = 0; k < f.K; ++k) {
      EXPECT_GT(rk.hypotheses[k].num_inliers, 10);
      EXPECT_GT(rk.hypotheses[k].cam_from_obj.translation.z(), 0);
      if (k > 0) {
        EXPECT_GE(rk.hypotheses[k - 1].score, rk.hypotheses[k].score);
      }
    }
    CoarsePoseOptions pnp;
    pnp.method = CoarsePoseMethod::kPnp;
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
