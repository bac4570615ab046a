#include "gigapose/train/losses.h"

#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// The reference fixture (testdata/reference/losses.pt, a byte-for-byte copy of ../shared/fixtures/reference/losses.pt,
// README §7): a plain dict str -> Tensor.
class LossesFixture : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::string path = testing::TestDataPath("reference/losses.pt");
    const std::vector<char> bytes = ReadBinaryFile(path);
    dict_ = new c10::impl::GenericDict(torch::pickle_load(bytes).toGenericDict());
  }
  static void TearDownTestSuite() {
    delete dict_;
    dict_ = nullptr;
  }
  static torch::Tensor Get(const std::string& key) {
    for (const auto& item : *dict_) {
      if (item.key().toStringRef() == key) return item.value().toTensor();
    }
    ADD_FAILURE() << "losses.pt has no key " << key;
    return torch::Tensor();
  }
  static void ExpectRelNear(const torch::Tensor& value, const std::string& key) {
    const double expected = Get(key).item<double>();
    const double actual = value.item<double>();
    EXPECT_NEAR(actual, expected, 1e-5 * std::max(1.0, std::abs(expected))) << key;
    EXPECT_NEAR(actual / expected, 1.0, 1e-5) << key;
  }
  static c10::impl::GenericDict* dict_;
};
c10::impl::GenericDict* LossesFixture::dict_ = nullptr;

TEST_F(LossesFixture, ConfigMatchesDefaults) {
  LossOptions options;
  EXPECT_DOUBLE_EQ(Get("cfg.tau").item<double>(), options.tau);
  EXPECT_NEAR(Get("cfg.inplane_eps").item<double>(), options.inplane_eps, 1e-12);
  EXPECT_NEAR(Get("cfg.scale_clamp_min").item<double>(), options.scale_clamp_min, 1e-12);
}

TEST_F(LossesFixture, InfoNceMatchesReference) {
  for (const std::string prefix : {"infonce", "infonce_raw"}) {
    const torch::Tensor loss = InfoNceLoss(Get(prefix + ".query"), Get(prefix + ".ref"), LossOptions().tau,
                                           Get(prefix + ".labels"));
    ExpectRelNear(loss, prefix + ".loss");
    // Default labels are the diagonal, which is what the fixture uses.
    ExpectRelNear(InfoNceLoss(Get(prefix + ".query"), Get(prefix + ".ref")), prefix + ".loss");
  }
}

TEST_F(LossesFixture, ScaleLossMatchesReference) {
  for (const std::string prefix : {"scale", "scale_clamped"}) {
    ExpectRelNear(ScaleLoss(Get(prefix + ".pred"), Get(prefix + ".gt")), prefix + ".loss");
  }
}

TEST_F(LossesFixture, InplaneLossMatchesReference) {
  const torch::Tensor gt = Get("inplane.gt_cos_sin");
  const torch::Tensor pred = Get("inplane.pred_cos_sin");
  EXPECT_TRUE(torch::allclose(CosSin(Get("inplane.gt_angle")), gt, 1e-6, 1e-6));
  ExpectRelNear(InplaneLoss(pred, gt), "inplane.loss");
  ExpectRelNear(InplaneGeodesicDistance(pred, gt), "inplane.geodesic_distance");
  // Unit predictions: normalising again changes nothing.
  ExpectRelNear(InplaneLoss(pred, gt, 1e-6, /*normalize=*/true), "inplane.loss");
}

TEST(Losses, InfoNceIsLowWhenPairsMatchAndHasGradient) {
  torch::manual_seed(0);
  const torch::Tensor a = torch::randn({20, 16});
  const torch::Tensor b = torch::randn({20, 16}, torch::requires_grad());
  const torch::Tensor matched = InfoNceLoss(a, a);
  const torch::Tensor random = InfoNceLoss(a, b);
  EXPECT_LT(matched.item<double>(), random.item<double>());
  random.backward();
  EXPECT_GT(b.grad().abs().sum().item<double>(), 0.0);
  EXPECT_THROW(InfoNceLoss(torch::zeros({0, 16}), torch::zeros({0, 16})), gigapose::Error);
  EXPECT_THROW(InfoNceLoss(a, torch::zeros({19, 16})), gigapose::Error);
}

TEST(Losses, WarmupUsesMseThenLogAndGeodesic) {
  const torch::Tensor pred_scale = torch::tensor({1.0, 2.0, 0.5}, torch::kFloat64);
  const torch::Tensor gt_scale = torch::tensor({1.5, 1.0, 0.5}, torch::kFloat64);
  const torch::Tensor angles = torch::tensor({0.1, 1.0, 3.0}, torch::kFloat64);
  const torch::Tensor gt_cs = CosSin(angles);
  const torch::Tensor pred_cs = CosSin(angles + 0.2);
  const RegressionLosses warm = ComputeRegressionLosses(pred_scale, pred_cs, gt_scale, gt_cs, 199);
  EXPECT_TRUE(warm.warmup);
  EXPECT_NEAR(warm.scale.item<double>(), (0.25 + 1.0 + 0.0) / 3, 1e-12);
  EXPECT_NEAR(warm.inplane.item<double>(), ((pred_cs - gt_cs).pow(2)).mean().item<double>(), 1e-12);
  const RegressionLosses after = ComputeRegressionLosses(pred_scale, pred_cs, gt_scale, gt_cs, 200);
  EXPECT_FALSE(after.warmup);
  const double l1 = std::log(1.0 / 1.5), l2 = std::log(2.0);
  EXPECT_NEAR(after.scale.item<double>(), (l1 * l1 + l2 * l2) / 3, 1e-12);
  EXPECT_NEAR(after.inplane.item<double>(), 0.2, 1e-9);
}

TEST(Losses, OptionsCheckRejectsImpossibleValues) {
  LossOptions options;
  options.tau = 0;
  EXPECT_THROW(options.Check(), gigapose::Error);
  options = LossOptions();
  options.warmup_steps = -1;
  EXPECT_THROW(options.Check(), gigapose::Error);
  options = LossOptions();
  options.inplane_norm_weight = -0.1;
  EXPECT_THROW(options.Check(), gigapose::Error);
  EXPECT_EQ(LossOptions().inplane_norm_weight, 0.0);  // off by default: the reference has no such term
  for (auto bad : {+[](LossOptions* o) { o->angle_rank_weight = -1; },
                   +[](LossOptions* o) { o->angle_rank_tau = 0; },
                   +[](LossOptions* o) { o->angle_rank_copies = 1; },
                   +[](LossOptions* o) { o->angle_rank_step_deg = 90; },
                   +[](LossOptions* o) { o->angle_rank_grid = 17; }}) {
    options = LossOptions();
    bad(&options);
    EXPECT_THROW(options.Check(), gigapose::Error);
  }
  EXPECT_EQ(LossOptions().angle_rank_weight, 0.0);  // off by default: not in the reference
}

// The penalty is 0 on the unit circle, (|v| - 1)^2 elsewhere, and pulls two saturated tanh units, (1, 1),
// back towards length 1.
TEST(Losses, InplaneNormPenaltyIsZeroOnTheUnitCircleAndPullsSaturatedOutputsBack) {
  EXPECT_NEAR(InplaneNormPenalty(CosSin(torch::tensor({0.0, 1.0, 4.0}, torch::kFloat64))).item<double>(), 0.0, 1e-12);
  const torch::Tensor v = torch::tensor({{0.6, 0.0}, {1.0, 1.0}}, torch::dtype(torch::kFloat64).requires_grad(true));
  const torch::Tensor p = InplaneNormPenalty(v);
  EXPECT_NEAR(p.item<double>(), (0.16 + std::pow(std::sqrt(2.0) - 1, 2)) / 2, 1e-12);
  p.backward();
  EXPECT_LT(v.grad()[0][0].item<double>(), 0);  // too short: grows
  EXPECT_GT(v.grad()[1][0].item<double>(), 0);  // too long: shrinks
  EXPECT_GT(v.grad()[1][1].item<double>(), 0);
  EXPECT_THROW(InplaneNormPenalty(torch::zeros({0, 2})), gigapose::Error);
  EXPECT_THROW(InplaneNormPenalty(torch::zeros({3, 3})), gigapose::Error);
}

// AngleRankLoss on hand-made cells (D = 2, a 2 x 2 grid). Pair 0: the query's two object cells are the unit
// vectors e0 and e1; copy 0 holds both (score 1), copy 1 only e0 (score (1 + 0) / 2 = 0.5). Pair 1 has no query
// object cell and is left out. The loss is the cross-entropy of softmax((1, 0.5) / tau) with copy 0 the target.
TEST(Losses, AngleRankLossScoresEachCopyAsTheSearchAndRanksTheGtCopyFirst) {
  const torch::Tensor e0 = torch::tensor({1.0f, 0.0f}), e1 = torch::tensor({0.0f, 1.0f});
  torch::Tensor query = torch::zeros({2, 2, 2, 2});
  query.index_put_({0, torch::indexing::Slice(), 0, 0}, e0);
  query.index_put_({0, torch::indexing::Slice(), 0, 1}, e1);
  query.index_put_({1, torch::indexing::Slice(), 0, 0}, e0);
  const torch::Tensor query_cells = torch::tensor({{1, 1, 0, 0}, {0, 0, 0, 0}}).to(torch::kBool);
  torch::Tensor copies = torch::zeros({2, 2, 2, 2, 2});
  copies.index_put_({0, 0, torch::indexing::Slice(), 1, 0}, e0);
  copies.index_put_({0, 0, torch::indexing::Slice(), 1, 1}, e1);
  copies.index_put_({0, 1, torch::indexing::Slice(), 0, 0}, e0);
  copies.index_put_({0, 1, torch::indexing::Slice(), 1, 1}, e1);  // a background cell: not matched
  copies.index_put_({1, torch::indexing::Slice(), 0, 0, 0}, 1.0f);
  const torch::Tensor copy_cells =
      torch::tensor({{{0, 0, 1, 1}, {1, 0, 0, 0}}, {{1, 0, 0, 0}, {1, 0, 0, 0}}}).to(torch::kBool);
  copies.requires_grad_(true);
  const double tau = 0.1;
  const AngleRankResult r = AngleRankLoss(query, query_cells, copies, copy_cells, tau);
  EXPECT_NEAR(r.scores[0][0].item<float>(), 1.0, 1e-6);
  EXPECT_NEAR(r.scores[0][1].item<float>(), 0.5, 1e-6);
  EXPECT_EQ(r.num_pairs, 1);
  EXPECT_DOUBLE_EQ(r.accuracy, 1.0);
  EXPECT_NEAR(r.loss.item<double>(), std::log(1 + std::exp(-0.5 / tau)), 1e-5);
  r.loss.backward();
  EXPECT_GT(copies.grad().abs().sum().item<double>(), 0) << "the loss reaches the copies' features";
  // The GT copy ranked second: accuracy 0, loss log(1 + e^{0.5 / tau}).
  const AngleRankResult swapped = AngleRankLoss(query, query_cells, copies.detach().flip(1), copy_cells.flip(1), tau);
  EXPECT_DOUBLE_EQ(swapped.accuracy, 0.0);
  EXPECT_NEAR(swapped.loss.item<double>(), std::log(1 + std::exp(0.5 / tau)), 1e-4);
  // Nothing usable: a zero loss, not a NaN.
  EXPECT_EQ(AngleRankLoss(query, torch::zeros_like(query_cells), copies, copy_cells, tau).loss.item<double>(), 0.0);
  // A copy without an object cell is left out of the softmax: the loss is that of the other copies alone.
  const torch::Tensor three = torch::cat({copies.detach(), copies.detach().select(1, 1).unsqueeze(1)}, 1);
  torch::Tensor three_cells = torch::cat({copy_cells, copy_cells.select(1, 1).unsqueeze(1)}, 1);
  three_cells.select(1, 2).fill_(false);
  const AngleRankResult left_out = AngleRankLoss(query, query_cells, three, three_cells, tau);
  EXPECT_EQ(left_out.num_pairs, 1);
  EXPECT_NEAR(left_out.loss.item<double>(), r.loss.item<double>(), 1e-6);
  EXPECT_EQ(AngleSearchScores(query, query_cells, three, three_cells)[0][2].item<float>(), -2.0f);
  // Copy 0 without a cell: the pair is left out.
  torch::Tensor no_first = copy_cells.clone();
  no_first.select(1, 0).fill_(false);
  EXPECT_EQ(AngleRankLoss(query, query_cells, copies.detach(), no_first, tau).num_pairs, 0);
  EXPECT_THROW(AngleRankLoss(query, query_cells, copies.select(1, 0), copy_cells, tau), gigapose::Error);
  EXPECT_THROW(AngleRankLoss(query, query_cells, copies, copy_cells, 0.0), gigapose::Error);
}

}  // namespace
}  // namespace gigapose
