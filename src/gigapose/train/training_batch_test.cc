#include "gigapose/train/training_batch.h"

#include <cmath>
#include <map>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "gigapose/estimators/ransac.h"
#include "gigapose/pipeline/rotated_crop.h"
#include "gigapose/retrieval/local_similarity.h"
#include "gigapose/train/train_testing.h"
#include "gigapose/train/trainer.h"
#include "gigapose/util/check.h"

namespace gigapose {
namespace {

// Copy 0 of the angle copies is turned like the query: through the pair's GT patch pairs (template cell -> query
// cell) and the copy's own (template cell -> copy cell), the copy's cells map onto the query's cells by a
// rotation under half a step plus the GT's and the renders' own error. A copy turned the other way (-theta)
// would not.
TEST(TrainingBatch, AngleCopyZeroIsTurnedLikeTheQuery) {
  const TrainOptions o = testing::SmallBoxPairsOptions();
  PairSampler sampler(MakeMeshSource(o), o.sampler);
  std::vector<TrainingPair> pairs;
  for (uint64_t seed = 41; seed <= 56; ++seed) pairs.push_back(sampler.Sample(seed));
  AngleCopies copies;
  copies.count = 4;
  const TrainingBatch batch = CollateBatch(pairs, false, copies);
  ASSERT_EQ(batch.angle_copy_images.size(0), 64);
  ASSERT_EQ(batch.angle_copy_cells.sizes(), torch::IntArrayRef({16, 4, 144}));
  ASSERT_EQ(batch.query_cells.sizes(), torch::IntArrayRef({16, 144}));
  EXPECT_TRUE(torch::equal(CollateBatch(pairs, false, copies).angle_copy_images, batch.angle_copy_images))
      << "the angles come from the pair's seed";
  const double step = 22.5 * M_PI / 180;
  int turned_like_query = 0, measured = 0, opposite_measured = 0, opposite_turned_like_query = 0;
  for (size_t i = 0; i < pairs.size(); ++i) {
    const std::vector<uint8_t> query_cells = PatchMaskFromImageMask(pairs[i].query_mask, 12);
    for (int c = 0; c < 144; ++c) ASSERT_EQ(batch.query_cells[i][c].item<bool>(), query_cells[c] != 0);
    const double first = batch.angle_copy_angles[i][0].item<double>();
    EXPECT_LE(std::abs(std::remainder(first - pairs[i].inplane_angle, 2 * M_PI)), step / 2 + 1e-9);
    EXPECT_NEAR(std::remainder(batch.angle_copy_angles[i][1].item<double>() - first, 2 * M_PI), step, 1e-9);
    EXPECT_NEAR(std::remainder(batch.angle_copy_angles[i][2].item<double>() - first, 2 * M_PI), -step, 1e-9);
    EXPECT_GE(std::abs(std::remainder(batch.angle_copy_angles[i][3].item<double>() - first, 2 * M_PI)),
              2 * step - 1e-9);
    const double tolerance = step / 2 + 10 * M_PI / 180;
    // The rotation from the cells of a copy turned by `angle` onto the query's cells (NaN: too few shared cells).
    auto residual_rotation = [&](double angle) {
      const RotatedCrop copy = RotateCrop(pairs[i].template_rgb, pairs[i].template_mask, angle);
      std::map<int, PatchCell> copy_of_template;
      for (const PatchMatch& m : copy.matches) copy_of_template[m.templ.index()] = m.query;
      std::vector<Eigen::Vector2d> from, to;
      for (const PatchMatch& m : pairs[i].correspondences.matches) {
        const auto it = copy_of_template.find(m.templ.index());
        if (it == copy_of_template.end()) continue;
        from.emplace_back(it->second.x, it->second.y);
        to.emplace_back(m.query.x, m.query.y);
      }
      Eigen::Matrix3d query_from_copy;
      if (from.size() < 6 || !FitSimilarity2d(from, to, &query_from_copy)) return std::nan("");
      return std::atan2(query_from_copy(1, 0), query_from_copy(0, 0));
    };
    const double residual = residual_rotation(first);
    if (std::isnan(residual)) continue;
    ++measured;
    turned_like_query += std::abs(residual) < tolerance;
    if (std::abs(std::remainder(2 * pairs[i].inplane_angle, 2 * M_PI)) > 3 * tolerance) {  // -theta far from theta
      const double opposite = residual_rotation(-pairs[i].inplane_angle);
      if (std::isnan(opposite)) continue;
      ++opposite_measured;
      opposite_turned_like_query += std::abs(opposite) < tolerance;
    }
  }
  ASSERT_GE(measured, 12);
  EXPECT_GE(turned_like_query, measured - 1);
  ASSERT_GE(opposite_measured, 3);
  EXPECT_EQ(opposite_turned_like_query, 0) << "the test tells the two turns apart";
}

// AngleCopies::other_views: each other view turned by copy 0's angle plus 1 .. 15 steps (the search's other
// angles), with its object cells; the candidates come from the pair alone.
TEST(TrainingBatch, OtherViewCandidatesAreTurnedByEveryAngleButCopyZeros) {
  TrainOptions o = testing::SmallBoxPairsOptions();
  o.sampler.other_views = 2;
  PairSampler sampler(MakeMeshSource(o), o.sampler);
  const std::vector<TrainingPair> pairs = {sampler.Sample(61), sampler.Sample(62), sampler.Sample(63)};
  AngleCopies copies;
  copies.count = 3;
  copies.other_views = true;
  const TrainingBatch batch = CollateBatch(pairs, false, copies);
  ASSERT_EQ(batch.other_view_images.sizes(), torch::IntArrayRef({3 * 2 * 15, 3, 224, 224}));
  ASSERT_EQ(batch.other_view_cells.sizes(), torch::IntArrayRef({3, 2, 15, 144}));
  ASSERT_EQ(batch.other_view_angles.sizes(), torch::IntArrayRef({3, 2, 15}));
  const double step = 22.5 * M_PI / 180;
  int with_cells = 0;
  for (int i = 0; i < 3; ++i) {
    const double first = batch.angle_copy_angles[i][0].item<double>();
    for (int v = 0; v < 2; ++v) {
      for (int j = 0; j < 15; ++j) {
        EXPECT_NEAR(batch.other_view_angles[i][v][j].item<double>(), first + (j + 1) * step, 1e-9);
        with_cells += batch.other_view_cells[i][v][j].any().item<bool>();
      }
    }
    // Candidate (i, 1, 4) is the pair's second other view turned by its angle.
    const RotatedCrop turned = RotateCrop(pairs[i].other_views[1].rgb, pairs[i].other_views[1].mask,
                                          batch.other_view_angles[i][1][4].item<double>());
    const torch::Tensor rgb = torch::from_blob(turned.rgb.data, {224, 224, 3}, torch::kUInt8).permute({2, 0, 1});
    const torch::Tensor mean = torch::tensor({0.48145466f, 0.4578275f, 0.40821073f}).view({3, 1, 1});
    const torch::Tensor std = torch::tensor({0.26862954f, 0.26130258f, 0.27577711f}).view({3, 1, 1});
    const torch::Tensor expected = (rgb.to(torch::kFloat32) / 255.0f - mean) / std;
    EXPECT_LT((batch.other_view_images[(i * 2 + 1) * 15 + 4] - expected).abs().max().item<float>(), 1e-5);
    const TrainingBatch one = CollateBatch({pairs[i]}, false, copies);
    EXPECT_TRUE(torch::equal(one.other_view_images, batch.other_view_images.slice(0, i * 30, (i + 1) * 30)))
        << "the candidates come from the pair alone";
  }
  EXPECT_GT(with_cells, 80) << "most candidates of boxes do not look like copy 0";
  AngleCopies without = copies;
  without.other_views = false;
  EXPECT_FALSE(CollateBatch(pairs, false, without).other_view_images.defined());
  const TrainOptions plain = testing::SmallBoxPairsOptions();
  PairSampler plain_sampler(MakeMeshSource(plain), plain.sampler);
  EXPECT_THROW(CollateBatch({plain_sampler.Sample(61)}, false, copies), gigapose::Error) << "pairs without other views";
}

TEST(TrainingBatch, OtherViewStepsSpreadTheCandidatesFromOneStepAboveToOneBelow) {
  AngleCopies copies;
  EXPECT_EQ(OtherViewSteps(copies), std::vector<int>({1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15}));
  copies.other_view_angles = 5;
  EXPECT_EQ(OtherViewSteps(copies), std::vector<int>({1, 5, 8, 12, 15}));
  copies.other_view_angles = 2;
  EXPECT_EQ(OtherViewSteps(copies), std::vector<int>({1, 15}));
  copies.other_view_angles = 40;
  EXPECT_EQ(OtherViewSteps(copies).size(), 15u);
  copies.other_view_angles = 1;
  EXPECT_THROW(OtherViewSteps(copies), gigapose::Error);
}

// LooksAlike: a crop looks like itself and like a copy with a little noise, not like the crop turned a quarter.
TEST(TrainingBatch, LooksAlikeTellsTheSamePictureFromAnother) {
  const TrainOptions o = testing::SmallBoxPairsOptions();
  PairSampler sampler(MakeMeshSource(o), o.sampler);
  const TrainingPair pair = sampler.Sample(71);
  EXPECT_TRUE(LooksAlike(pair.template_rgb, pair.template_mask, pair.template_rgb, pair.template_mask));
  cv::Mat noisy = pair.template_rgb.clone();
  cv::add(noisy, cv::Scalar(8, 8, 8), noisy, pair.template_mask);
  EXPECT_TRUE(LooksAlike(noisy, pair.template_mask, pair.template_rgb, pair.template_mask));
  const RotatedCrop quarter = RotateCrop(pair.template_rgb, pair.template_mask, M_PI / 2);
  EXPECT_FALSE(LooksAlike(quarter.rgb, quarter.mask, pair.template_rgb, pair.template_mask));
  EXPECT_FALSE(LooksAlike(pair.query_rgb, pair.query_mask, pair.template_rgb, pair.template_mask));
  EXPECT_THROW(LooksAlike(pair.template_rgb, pair.template_mask, pair.template_mask, pair.template_mask),
               gigapose::Error);
}

}  // namespace
}  // namespace gigapose
