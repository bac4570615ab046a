#include "gigapose/retrieval/local_similarity.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gigapose/nn/pt_fixture.h"
#include "gigapose/util/check.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

constexpr int kP = 256;

void ExpectSameReport(const LocalSimilarityReport& a, const LocalSimilarityReport& b) {
  ASSERT_EQ(a.template_scores.size(), b.template_scores.size());
  for (size_t n = 0; n < a.template_scores.size(); ++n) EXPECT_NEAR(a.template_scores[n], b.template_scores[n], 1e-6);
  ASSERT_EQ(a.candidates.size(), b.candidates.size());
  for (size_t k = 0; k < a.candidates.size(); ++k) {
    const auto &ca = a.candidates[k], &cb = b.candidates[k];
    EXPECT_EQ(ca.template_id, cb.template_id) << "rank " << k;
    EXPECT_NEAR(ca.score, cb.score, 1e-6);
    ASSERT_EQ(ca.matches.size(), cb.matches.size()) << "rank " << k;
    for (size_t i = 0; i < ca.matches.size(); ++i) {
      EXPECT_EQ(ca.matches[i].query, cb.matches[i].query) << "rank " << k << " match " << i;
      EXPECT_EQ(ca.matches[i].templ, cb.matches[i].templ) << "rank " << k << " match " << i;
      EXPECT_NEAR(ca.matches[i].similarity, cb.matches[i].similarity, 1e-6);
    }
    for (int t = 0; t < kP; ++t) EXPECT_NEAR(ca.score_pts[t], cb.score_pts[t], 1e-6);
  }
}

TEST(PatchMask, NearestSamplesTopLeftPixel) {
  std::vector<float> mask(224 * 224, 0.f);
  // Only the top-left pixel of patch (row 3, col 5) is set, plus a pixel that is not a sample point.
  mask[(14 * 3) * 224 + 14 * 5] = 1.f;
  mask[(14 * 7 + 7) * 224 + 14 * 2 + 7] = 1.f;
  const auto m = PatchMaskFromImageMask(mask.data(), 224, 224, 16);
  ASSERT_EQ(m.size(), 256u);
  for (int i = 0; i < 256; ++i) EXPECT_EQ(m[i], i == 3 * 16 + 5 ? 1 : 0) << i;
  cv::Mat as_u8;
  cv::Mat(224, 224, CV_32F, mask.data()).convertTo(as_u8, CV_8U, 255);
  EXPECT_EQ(PatchMaskFromImageMask(as_u8, 16), m);
  EXPECT_EQ(PatchMaskFromImageMask(cv::Mat(224, 224, CV_32F, mask.data()), 16), m);
  EXPECT_THROW(PatchMaskFromImageMask(cv::Mat(224, 224, CV_8UC3), 16), Error);
}

TEST(LocalSimilarityOptions, CheckRejectsBadValues) {
  LocalSimilarityOptions o;
  EXPECT_NO_THROW(o.Check());
  o.k = 0;
  EXPECT_THROW(o.Check(), Error);
  o = {};
  o.image_size = 225;
  EXPECT_THROW(o.Check(), Error);
}

// Random data with structured matches so that many patches pass the 0.5 threshold and the cycle test.
struct RandomProblem {
  int N, D;
  std::vector<float> templates, query;
  std::vector<uint8_t> tmasks, qmask;
};

RandomProblem MakeProblem(int N, int D, double fill, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0, 1);
  std::uniform_real_distribution<double> u(0, 1);
  RandomProblem pr{N, D, {}, {}, {}, {}};
  pr.query.resize(static_cast<size_t>(D) * kP);
  for (float& v : pr.query) v = g(rng);
  pr.qmask.resize(kP);
  for (auto& m : pr.qmask) m = u(rng) < fill;
  pr.templates.resize(static_cast<size_t>(N) * D * kP);
  pr.tmasks.resize(static_cast<size_t>(N) * kP);
  for (int n = 0; n < N; ++n) {
    const int shift = n % 3;
    const float noise = 0.3f + 0.1f * (n % 5);
    for (int s = 0; s < kP; ++s) {
      pr.tmasks[n * kP + s] = u(rng) < fill;
      const int t = (s + shift) % kP;
      for (int c = 0; c < D; ++c)
        pr.templates[(static_cast<size_t>(n) * D + c) * kP + s] =
            (n % 2 == 0 ? pr.query[static_cast<size_t>(c) * kP + t] : 0.f) + noise * g(rng);
    }
  }
  return pr;
}

TEST(LocalSimilarity, FastEqualsNaiveOnRandomData) {
  for (const int D : {16, 64}) {
    const RandomProblem pr = MakeProblem(40, D, 0.5, 7 + D);
    const FeatureMapsView tv{pr.templates.data(), pr.N, D, 16};
    const FeatureMapsView qv{pr.query.data(), 1, D, 16};
    const auto naive = LocalSimilarityNaive(tv, pr.tmasks, qv, pr.qmask);
    const TemplateIndex bank(tv, pr.tmasks);
    const auto fast = bank.Search(qv, pr.qmask);
    int kept = 0;
    for (const auto& c : naive.candidates) kept += c.num_kept();
    EXPECT_GT(kept, 50) << "the random problem should keep matches";
    ExpectSameReport(naive, fast);
  }
}

TEST(LocalSimilarity, BatchEqualsSingleAndHandlesEmptyMask) {
  const int D = 32;
  RandomProblem a = MakeProblem(20, D, 0.6, 11), b = MakeProblem(20, D, 0.4, 12);
  const FeatureMapsView tv{a.templates.data(), a.N, D, 16};
  const TemplateIndex bank(tv, a.tmasks);
  std::vector<float> queries = a.query;
  queries.insert(queries.end(), b.query.begin(), b.query.end());
  queries.insert(queries.end(), a.query.begin(), a.query.end());
  const std::vector<uint8_t> empty(kP, 0);
  const auto batch = bank.SearchBatch(FeatureMapsView{queries.data(), 3, D, 16}, {a.qmask, b.qmask, empty});
  ASSERT_EQ(batch.size(), 3u);
  ExpectSameReport(batch[0], bank.Search(FeatureMapsView{a.query.data(), 1, D, 16}, a.qmask));
  ExpectSameReport(batch[1], bank.Search(FeatureMapsView{b.query.data(), 1, D, 16}, b.qmask));
  ExpectSameReport(batch[1], LocalSimilarityNaive(tv, a.tmasks, FeatureMapsView{b.query.data(), 1, D, 16}, b.qmask));
  for (float s : batch[2].template_scores) EXPECT_EQ(s, 0.f);
  // All scores 0: top-K ties resolve to the lowest ids.
  ASSERT_EQ(batch[2].candidates.size(), 5u);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(batch[2].candidates[k].template_id, k);
}

// LocalSimilarityOptions::bf16: bf16 unit vectors move each cosine by about 1e-2 at most, so every template score
// (a mean over 256 patches) stays within 0.02 of fp32's and the clear winners of this problem keep their ranks.
// 200 templates of 64 channels make several GEMM groups, padded; in a batch of two each query gets its own search.
// Without a bf16 matmul (older CPUs) the index falls back to fp32: then the reports are the fp32 ones exactly.
TEST(LocalSimilarity, Bf16SearchAgreesWithFp32) {
  const int D = 64;
  const RandomProblem a = MakeProblem(200, D, 0.5, 21), b = MakeProblem(200, D, 0.7, 22);
  const FeatureMapsView tv{a.templates.data(), a.N, D, 16};
  LocalSimilarityOptions bf16_options;
  bf16_options.bf16 = true;
  const TemplateIndex fp32(tv, a.tmasks), bf16(tv, a.tmasks, bf16_options);
  EXPECT_FALSE(fp32.uses_bf16());
  // The second query: the first with another mask (b's).
  std::vector<float> queries = a.query;
  queries.insert(queries.end(), a.query.begin(), a.query.end());
  const FeatureMapsView qv{queries.data(), 2, D, 16};
  const auto exact = fp32.SearchBatch(qv, {a.qmask, b.qmask});
  const auto low = bf16.SearchBatch(qv, {a.qmask, b.qmask});
  ASSERT_EQ(low.size(), 2u);
  for (int q = 0; q < 2; ++q) {
    SCOPED_TRACE("query " + std::to_string(q));
    if (!bf16.uses_bf16()) {
      ExpectSameReport(exact[q], low[q]);
      continue;
    }
    double worst = 0;
    for (int n = 0; n < a.N; ++n) worst = std::max(worst, std::abs(double(low[q].template_scores[n]) - exact[q].template_scores[n]));
    EXPECT_LE(worst, 0.02) << "largest score difference";
    EXPECT_GT(worst, 0.0) << "bf16 should round the similarities";
    for (int k = 0; k < 3; ++k) EXPECT_EQ(low[q].candidates[k].template_id, exact[q].candidates[k].template_id) << k;
    // The query alone: the same search (another GEMM shape, so up to the f32 rounding).
    const auto single = bf16.Search(FeatureMapsView{queries.data() + q * static_cast<size_t>(D) * kP, 1, D, 16},
                                    q == 0 ? a.qmask : b.qmask);
    for (int n = 0; n < a.N; ++n) EXPECT_NEAR(single.template_scores[n], low[q].template_scores[n], 1e-5) << n;
  }
}

TEST(LocalSimilarity, RejectsBadShapes) {
  const RandomProblem pr = MakeProblem(3, 8, 0.5, 1);
  const FeatureMapsView tv{pr.templates.data(), pr.N, 8, 16};
  EXPECT_THROW(TemplateIndex(tv, std::vector<uint8_t>(10, 1)), Error);
  const TemplateIndex bank(tv, pr.tmasks);
  EXPECT_THROW(bank.Search(FeatureMapsView{pr.query.data(), 1, 4, 16}, pr.qmask), Error);
  EXPECT_THROW(bank.Search(FeatureMapsView{pr.query.data(), 1, 8, 14}, pr.qmask), Error);
}

// On the in-repository subset (testdata/reference/matching_subset.pt: both detections; per object the retrieved and
// related templates plus a few unrelated ones, `subset.template_ids` naming them; template masks at the 16 x 16
// pixels the official nearest reduction reads) and, when ../shared holds it, the full official fixture (162
// templates, 224 x 224 masks). Every size and count comes from the file. Each template's score depends on that
// template alone, so the subset's top-k is the official top-k as long as it keeps those templates (it does).
class MatchingFixture : public ::testing::TestWithParam<std::string> {};

TEST_P(MatchingFixture, ParityWithReferenceFixture) {
  const std::string shared = "fixtures/reference/matching.pt";
  const std::string path = testing::FixturePath(GetParam(), "reference/matching_subset.pt", shared);
  if (path.empty()) GTEST_SKIP() << testing::MissingSharedMessage(shared);
  const PtFixture fx = PtFixture::Load(path);
  const auto labels = fx.Get("labels").AsInt64();
  const FixtureTensor& feats_t = fx.Get("template_feats");
  ASSERT_EQ(feats_t.shape.size(), 5u);
  const int num_obj = static_cast<int>(feats_t.shape[0]), N = static_cast<int>(feats_t.shape[1]);
  const int D = static_cast<int>(feats_t.shape[2]), grid = static_cast<int>(feats_t.shape[3]);
  ASSERT_EQ(feats_t.shape[4], grid);
  const int P = grid * grid;
  // The template ids of the fixture's rows (all of them, in order, in the official file).
  std::vector<int64_t> template_ids;
  if (fx.Has("subset.template_ids")) {
    template_ids = fx.Get("subset.template_ids").AsInt64();
    ASSERT_EQ(fx.Get("subset.template_ids").shape, (std::vector<int64_t>{num_obj, N}));
  } else {
    for (int o = 0; o < num_obj; ++o)
      for (int n = 0; n < N; ++n) template_ids.push_back(n);
  }
  const auto feats = feats_t.AsFloat();
  const FixtureTensor& bank_t = fx.Get("template_mask_bank");
  const int bank_h = static_cast<int>(bank_t.shape[1]), bank_w = static_cast<int>(bank_t.shape[2]);
  const auto bank_masks = bank_t.AsFloat();
  const auto mask_index = fx.Get("template_mask_index").AsInt64();
  const FixtureTensor& tar_mask_t = fx.Get("tar_mask");
  const int mask_h = static_cast<int>(tar_mask_t.shape[1]), mask_w = static_cast<int>(tar_mask_t.shape[2]);
  const auto tar_feat = fx.Get("tar_feat").AsFloat();
  const auto tar_mask = tar_mask_t.AsFloat();
  const auto id_src = fx.Get("out.id_src").AsInt64();
  const auto score_src = fx.Get("out.score_src").AsFloat();
  const auto score_pts = fx.Get("out.score_pts").AsFloat();
  const auto tar_pts = fx.Get("out.tar_pts").AsInt64();
  const auto src_pts = fx.Get("out.src_pts").AsInt64();
  const auto tar_mask_16 = fx.Get("debug.tar_mask_16").AsInt64();
  const auto src_masks_16 = fx.Get("debug.src_masks_16").AsInt64();
  LocalSimilarityOptions options;
  options.k = static_cast<int>(fx.Get("cfg.k").scalar());
  options.sim_threshold = fx.Get("cfg.sim_threshold").scalar();
  options.patch_threshold = static_cast<int>(fx.Get("cfg.patch_threshold").scalar());
  EXPECT_EQ(options.k, LocalSimilarityOptions{}.k);
  EXPECT_EQ(options.sim_threshold, LocalSimilarityOptions{}.sim_threshold);
  EXPECT_EQ(options.patch_threshold, LocalSimilarityOptions{}.patch_threshold);
  EXPECT_EQ(fx.Get("cfg.image_size").scalar(), options.image_size);
  EXPECT_EQ(fx.Get("cfg.patch_size").scalar(), options.patch_size);
  EXPECT_EQ(grid, options.image_size / options.patch_size);
  const int K = options.k;
  ASSERT_EQ(fx.Get("out.id_src").shape[1], K);

  const int B = static_cast<int>(labels.size());
  ASSERT_EQ(fx.Get("out.id_src").shape[0], B);
  for (int b = 0; b < B; ++b) {
    SCOPED_TRACE("detection " + std::to_string(b));
    const int obj = static_cast<int>(labels[b] - 1);
    ASSERT_TRUE(obj >= 0 && obj < num_obj);
    std::vector<uint8_t> tmasks;
    for (int n = 0; n < N; ++n) {
      const auto m = PatchMaskFromImageMask(&bank_masks[mask_index[obj * N + n] * bank_h * bank_w], bank_h, bank_w,
                                            grid);
      for (int p = 0; p < P; ++p) EXPECT_EQ(m[p], src_masks_16[(static_cast<size_t>(b) * N + n) * P + p]);
      tmasks.insert(tmasks.end(), m.begin(), m.end());
    }
    const auto qmask = PatchMaskFromImageMask(&tar_mask[static_cast<size_t>(b) * mask_h * mask_w], mask_h, mask_w, grid);
    for (int p = 0; p < P; ++p) EXPECT_EQ(qmask[p], tar_mask_16[b * P + p]);

    const FeatureMapsView tv{&feats[static_cast<size_t>(obj) * N * D * P], N, D, grid};
    const FeatureMapsView qv{&tar_feat[static_cast<size_t>(b) * D * P], 1, D, grid};
    const TemplateIndex bank(tv, tmasks, options);
    const auto fast = bank.Search(qv, qmask);
    const auto naive = LocalSimilarityNaive(tv, tmasks, qv, qmask, options);
    for (const auto* rep : {&fast, &naive}) {
      ASSERT_EQ(static_cast<int>(rep->candidates.size()), K);
      for (int k = 0; k < K; ++k) {
        const auto& c = rep->candidates[k];
        ASSERT_TRUE(c.template_id >= 0 && c.template_id < N);
        EXPECT_EQ(template_ids[static_cast<size_t>(obj) * N + c.template_id], id_src[b * K + k]) << "rank " << k;
        EXPECT_NEAR(c.score, score_src[b * K + k], 1e-5);
        // The official rows: slot t holds (query, template) patches or (-1, -1); the matches are the filled slots,
        // in slot order, with similarity score_pts[t].
        size_t next = 0;
        for (int t = 0; t < P; ++t) {
          const size_t i = (static_cast<size_t>(b) * K + k) * P + t;
          EXPECT_NEAR(c.score_pts[t], score_pts[i], 1e-5);
          if (src_pts[2 * i] == -1) {
            EXPECT_EQ(tar_pts[2 * i], -1);
            continue;
          }
          ASSERT_LT(next, c.matches.size()) << "rank " << k << ": fewer matches than official slots";
          const PatchMatch& m = c.matches[next++];
          EXPECT_EQ(m.query, (PatchCell{static_cast<int>(tar_pts[2 * i]), static_cast<int>(tar_pts[2 * i + 1])}));
          EXPECT_EQ(m.templ, (PatchCell{static_cast<int>(src_pts[2 * i]), static_cast<int>(src_pts[2 * i + 1])}));
          EXPECT_NEAR(m.similarity, score_pts[i], 1e-5);
        }
        EXPECT_EQ(next, c.matches.size()) << "rank " << k << ": more matches than official slots";
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Fixtures, MatchingFixture, ::testing::ValuesIn(testing::FixtureSources()),
                         [](const auto& info) { return info.param; });

}  // namespace
}  // namespace gigapose
