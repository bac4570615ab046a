#include "gigapose/estimators/ransac.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include "gigapose/nn/pt_fixture.h"
#include "gigapose/util/check.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// testdata/reference/ransac_pose.pt: a byte-for-byte copy of the official fixture (testdata/README.md).
PtFixture LoadRansacFixture() { return PtFixture::Load(testing::TestDataPath("reference/ransac_pose.pt")); }

// Row `row` of the fixture's flattened [.., S, 2] / [.., S] tensors as patch matches: the slots that are not the
// official (-1, -1) empty ones, in slot order, with their predictions.
std::vector<PatchMatch> Slice(const PtFixture& fx, const std::string& prefix, int row, int S, const std::string& scale_key,
                              const std::string& inplane_key) {
  const auto src = fx.Get(prefix + "src_pts").AsInt64();
  const auto tar = fx.Get(prefix + "tar_pts").AsInt64();
  const auto scale = fx.Get(scale_key).AsFloat();
  const auto inplane = fx.Get(inplane_key).AsFloat();
  std::vector<PatchMatch> matches;
  for (int i = 0; i < S; ++i) {
    const size_t k = static_cast<size_t>(row) * S + i;
    if (src[2 * k] == -1) continue;  // the reference: mask = src_pts[:, 0] != -1
    PatchMatch m;
    m.templ = {static_cast<int>(src[2 * k]), static_cast<int>(src[2 * k + 1])};
    m.query = {static_cast<int>(tar[2 * k]), static_cast<int>(tar[2 * k + 1])};
    m.scale = scale[k];
    m.cos = inplane[2 * k];
    m.sin = inplane[2 * k + 1];
    matches.push_back(m);
  }
  return matches;
}

// The report against the fixture's outputs: M, failed, and the inliers, which the reference packs at the front of
// the row (slot order) with a score flag 1.
void ExpectReportMatches(const RansacReport& r, const std::vector<PatchMatch>& matches, const PtFixture& fx,
                         const std::string& m_key, const std::string& failed_key, const std::string& src_key,
                         const std::string& tar_key, const std::string& scores_key, int row, int S) {
  const auto M = fx.Get(m_key).AsFloat();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      EXPECT_NEAR(r.query_crop_from_template_crop(i, j), M[row * 9 + i * 3 + j], 1e-5) << m_key << " row " << row;
  EXPECT_EQ(r.failed, fx.Get(failed_key).AsInt64()[row] != 0) << "row " << row;
  const auto src = fx.Get(src_key).AsInt64();
  const auto tar = fx.Get(tar_key).AsInt64();
  const auto scores = fx.Get(scores_key).AsInt64();
  int n = 0;
  for (int i = 0; i < S; ++i) {
    const size_t k = static_cast<size_t>(row) * S + i;
    n += static_cast<int>(scores[k]);
    EXPECT_EQ(scores[k], i < r.num_inliers ? 1 : 0);
    if (i >= r.num_inliers) continue;
    const PatchMatch& m = matches[r.inliers[i]];
    EXPECT_EQ(m.templ, (PatchCell{static_cast<int>(src[2 * k]), static_cast<int>(src[2 * k + 1])})) << "row " << row << " inlier " << i;
    EXPECT_EQ(m.query, (PatchCell{static_cast<int>(tar[2 * k]), static_cast<int>(tar[2 * k + 1])})) << "row " << row << " inlier " << i;
  }
  EXPECT_EQ(r.num_inliers, n);
}

TEST(Ransac, ParityWithReferenceFixture) {
  const PtFixture fx = LoadRansacFixture();
  RansacOptions options;
  EXPECT_EQ(fx.Get("cfg.pixel_threshold").scalar(), options.pixel_threshold);
  EXPECT_EQ(fx.Get("cfg.patch_size").scalar(), options.patch_size);
  const auto num_inliers = fx.Get("ransac.num_inliers").AsInt64();
  const auto cand_score = fx.Get("ransac.candidate_score").AsFloat();
  const auto order = fx.Get("sorted.order").AsInt64();
  const auto sorted_scores = fx.Get("sorted.scores").AsFloat();
  const auto sorted_ids = fx.Get("sorted.id_src").AsInt64();
  const auto sorted_M = fx.Get("sorted.M").AsFloat();
  const auto sorted_failed = fx.Get("sorted.idx_failed").AsInt64();
  const auto id_src = fx.Get("in.id_src").AsInt64();
  // Detections x candidates x correspondence slots, from the fixture.
  const std::vector<int64_t>& shape = fx.Get("in.src_pts").shape;
  ASSERT_EQ(shape.size(), 4u);
  const int B = static_cast<int>(shape[0]), K = static_cast<int>(shape[1]), S = static_cast<int>(shape[2]);
  ASSERT_EQ(fx.Get("in.id_src").shape, (std::vector<int64_t>{B, K}));
  ASSERT_EQ(fx.Get("sorted.order").shape, (std::vector<int64_t>{B, K}));
  for (int b = 0; b < B; ++b) {
    SCOPED_TRACE("detection " + std::to_string(b));
    std::vector<RansacReport> reports;
    for (int k = 0; k < K; ++k) {
      const int row = b * K + k;
      const auto matches = Slice(fx, "in.", row, S, "in.relScale", "in.relInplane");
      const RansacReport r = EstimateSimilarityRansac(matches, options);
      ExpectReportMatches(r, matches, fx, "ransac.M", "ransac.idx_failed", "ransac.src_pts", "ransac.tar_pts", "ransac.scores",
                          row, S);
      EXPECT_EQ(r.num_inliers, num_inliers[row]);
      EXPECT_NEAR(r.score(), cand_score[row], 1e-7);
      reports.push_back(r);
    }
    const auto perm = OrderCandidatesByScore(reports);
    ASSERT_EQ(static_cast<int>(perm.size()), K);
    for (int k = 0; k < K; ++k) {
      EXPECT_EQ(perm[k], order[b * K + k]);
      const RansacReport& r = reports[perm[k]];
      EXPECT_NEAR(r.score(), sorted_scores[b * K + k], 1e-7);
      EXPECT_EQ(id_src[b * K + perm[k]], sorted_ids[b * K + k]);
      EXPECT_EQ(r.failed, sorted_failed[b * K + k] != 0);
      for (int i = 0; i < 9; ++i)
        EXPECT_NEAR(r.query_crop_from_template_crop(i / 3, i % 3), sorted_M[(b * K + k) * 9 + i], 1e-5);
    }
  }
}

// Every hand-made row of the fixture (README: no valid correspondence, exactly one, four with an outlier).
TEST(Ransac, EdgeRowsMatchReference) {
  const PtFixture fx = LoadRansacFixture();
  const std::vector<int64_t>& shape = fx.Get("edge.src_pts").shape;
  ASSERT_EQ(shape.size(), 3u);
  const int rows = static_cast<int>(shape[0]), S = static_cast<int>(shape[1]);
  std::set<int> valid_counts;
  for (int row = 0; row < rows; ++row) {
    SCOPED_TRACE("edge row " + std::to_string(row));
    const auto matches = Slice(fx, "edge.", row, S, "edge.relScale", "edge.relInplane");
    const int num_valid = static_cast<int>(matches.size());
    valid_counts.insert(num_valid);
    const RansacReport r = EstimateSimilarityRansac(matches);
    ExpectReportMatches(r, matches, fx, "edge.M", "edge.idx_failed", "edge.out_src_pts", "edge.out_tar_pts", "edge.out_scores",
                        row, S);
    EXPECT_EQ(r.num_valid, num_valid);
    if (num_valid == 0) {  // M stays the identity and the row does not count as failed
      EXPECT_FALSE(r.failed);
      EXPECT_TRUE(r.query_crop_from_template_crop.isIdentity());
    }
    if (num_valid == 1) {  // the single hypothesis has no other correspondence to agree with it
      EXPECT_TRUE(r.failed);
    }
  }
  EXPECT_TRUE(valid_counts.count(0) && valid_counts.count(1)) << "the fixture's edge rows cover 0 and 1 correspondence";
}

// Similarity in patch units that maps integer patches to integer patches: 90 deg rotation, scale `s`.
struct SyntheticSim {
  std::vector<PatchMatch> corr;
  std::vector<bool> is_inlier;
  Eigen::Matrix3d M;  // crop pixels
};

SyntheticSim MakeSynthetic(int num_inliers, int num_outliers, bool half_scale, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> u(0, 15);
  SyntheticSim s;
  const double scale = half_scale ? 0.5 : 1.0;
  // tar = scale * R90 * src + shift (patches): R90 (x, y) = (-y, x).
  const int shift_x = 15, shift_y = 1;
  s.M << 0, -scale, shift_x * 14.0, scale, 0, shift_y * 14.0, 0, 0, 1;
  std::vector<std::pair<int, int>> used;
  for (int i = 0; i < num_inliers + num_outliers; ++i) {
    int x = u(rng), y = u(rng);
    if (half_scale) x -= x % 2, y -= y % 2;
    const int tx = static_cast<int>(std::lround(-scale * y)) + shift_x, ty = static_cast<int>(std::lround(scale * x)) + shift_y;
    const bool inlier = i < num_inliers;
    int qx = tx, qy = ty;
    if (!inlier) qx = (tx + 5 + u(rng) % 6) % 16, qy = (ty + 5 + u(rng) % 6) % 16;  // >= 5 patches off
    PatchMatch m;
    m.templ = {x, y};
    m.query = {qx, qy};
    // The predicted scale / rotation are deliberately wrong: the Kabsch variant must not use them.
    m.scale = 2.0f;
    m.cos = 1.0f;
    m.sin = 0.0f;
    s.corr.push_back(m);
    s.is_inlier.push_back(inlier);
  }
  return s;
}

TEST(Ransac, TwoCorrespondenceKabschRecoversSimilarityExactly) {
  for (const bool half : {false, true}) {
    const SyntheticSim s = MakeSynthetic(20, 0, half, 3);
    RansacOptions options;
    options.method = CorrespondenceMethod::kTwoCorrespondenceKabsch;
    const RansacReport r = EstimateSimilarityRansac(s.corr, options);
    EXPECT_FALSE(r.failed);
    EXPECT_LT((r.query_crop_from_template_crop - s.M).norm(), 1e-9) << r.query_crop_from_template_crop;
  }
}

TEST(Ransac, TwoCorrespondenceKabschRobustToOutliers) {
  for (const bool half : {false, true}) {
    const SyntheticSim s = MakeSynthetic(24, 12, half, 5);
    RansacOptions options;
    options.method = CorrespondenceMethod::kTwoCorrespondenceKabsch;
    const RansacReport r = EstimateSimilarityRansac(s.corr, options);
    EXPECT_LT((r.query_crop_from_template_crop - s.M).norm(), 1e-9);
    // The winning pair is two inliers; the other 22 inliers are its inliers, and no outlier.
    EXPECT_EQ(r.num_inliers, 22);
    for (int i : r.inliers) EXPECT_TRUE(s.is_inlier[i]) << i;
    // Sampled pairs (fewer than all) with a fixed seed still find it and are deterministic.
    options.max_pair_hypotheses = 300;
    const RansacReport r2 = EstimateSimilarityRansac(s.corr, options), r3 = EstimateSimilarityRansac(s.corr, options);
    EXPECT_LT((r2.query_crop_from_template_crop - s.M).norm(), 1e-9);
    EXPECT_EQ(r2.inliers, r3.inliers);
  }
}

TEST(Ransac, OneCorrespondenceUsesPredictedScaleAndRotation) {
  SyntheticSim s = MakeSynthetic(20, 10, false, 9);
  for (PatchMatch& m : s.corr) {
    m.scale = 1.25f;  // |(c, s)| = 0.8 -> effective scale 1
    m.cos = 0.0f;
    m.sin = 0.8f;     // 90 deg
  }
  const RansacReport r = EstimateSimilarityRansac(s.corr);
  EXPECT_FALSE(r.failed);
  EXPECT_EQ(r.num_inliers, 19);
  EXPECT_LT((r.query_crop_from_template_crop - s.M).norm(), 1e-4);
  // The first inlier is the first maximal hypothesis (all inliers tie).
  EXPECT_EQ(r.best_hypothesis, 0);
  for (int i : r.inliers) EXPECT_TRUE(s.is_inlier[i]);
}

TEST(Ransac, FitSimilarityAndChecks) {
  Eigen::Matrix3d M;
  EXPECT_FALSE(FitSimilarity2d({Eigen::Vector2d(1, 1), Eigen::Vector2d(1, 1)},
                               {Eigen::Vector2d(0, 0), Eigen::Vector2d(3, 4)}, &M));
  ASSERT_TRUE(FitSimilarity2d({Eigen::Vector2d(10.5, 3.25), Eigen::Vector2d(-7, 40)},
                              {Eigen::Vector2d(1, 2), Eigen::Vector2d(30, -11)}, &M));
  EXPECT_LT((M.topLeftCorner<2, 2>() * Eigen::Vector2d(10.5, 3.25) + M.topRightCorner<2, 1>() -
             Eigen::Vector2d(1, 2)).norm(), 1e-9);
  EXPECT_LT((M.topLeftCorner<2, 2>() * Eigen::Vector2d(-7, 40) + M.topRightCorner<2, 1>() -
             Eigen::Vector2d(30, -11)).norm(), 1e-9);
  RansacOptions bad;
  bad.pixel_threshold = -1;
  EXPECT_THROW(bad.Check(), Error);
}

}  // namespace
}  // namespace gigapose
