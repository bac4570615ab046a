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

}  // namespace
}  // namespace gigapose
