#include "gigapose/retrieval/cell_aligned_similarity.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "gigapose/util/check.h"

namespace gigapose {
namespace {

constexpr int kGrid = 4, kCells = kGrid * kGrid, kDim = 3;

// Maps [n, kDim, kGrid, kGrid] with random unnormalised features.
std::vector<float> RandomMaps(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.f, 1.f);
  std::vector<float> maps(static_cast<size_t>(n) * kDim * kCells);
  for (float& v : maps) v = normal(rng);
  return maps;
}

// Map `index` of `maps` turned by 90 degrees (cell (x, y) takes the feature of cell (y, G - 1 - x)).
std::vector<float> Turned(const std::vector<float>& maps, int index) {
  std::vector<float> out(static_cast<size_t>(kDim) * kCells);
  const float* map = maps.data() + static_cast<size_t>(index) * kDim * kCells;
  for (int c = 0; c < kDim; ++c)
    for (int y = 0; y < kGrid; ++y)
      for (int x = 0; x < kGrid; ++x) out[(c * kGrid + y) * kGrid + x] = map[(c * kGrid + x) * kGrid + (kGrid - 1 - y)];
  return out;
}

LocalSimilarityOptions GridOptions() {
  LocalSimilarityOptions options;
  options.image_size = options.patch_size * kGrid;
  options.patch_threshold = 1;
  return options;
}

TEST(CellAlignedScores, ATemplateScoresOneAgainstItselfAndLessTurned) {
  const std::vector<float> maps = RandomMaps(2, 1);
  std::vector<float> both = maps;
  const std::vector<float> turned = Turned(maps, 0);
  both.insert(both.end(), turned.begin(), turned.end());  // template 2 = template 0 turned by 90 degrees
  const std::vector<uint8_t> masks(3 * kCells, 1);
  const TemplateIndex index(FeatureMapsView{both.data(), 3, kDim, kGrid}, masks, GridOptions());
  const std::vector<uint8_t> query_mask(kCells, 1);
  const std::vector<float> scores =
      CellAlignedScores(index, FeatureMapsView{maps.data(), 1, kDim, kGrid}, query_mask);  // query = template 0
  ASSERT_EQ(scores.size(), 3u);
  EXPECT_NEAR(scores[0], 1.f, 1e-5);
  EXPECT_LT(scores[1], 0.9f);
  // The turned template holds the same features in other cells: the reference's similarity, which looks for each
  // query patch's match anywhere on the template (its cycle test allowing), still scores it near the template
  // itself (0.875 against 0.9375 here).
  const LocalSimilarityReport patch = index.Search(FeatureMapsView{maps.data(), 1, kDim, kGrid}, query_mask);
  EXPECT_GT(patch.template_scores[2], 0.8f * patch.template_scores[0]);
  EXPECT_LT(scores[2], 0.5f * scores[0]);
}

TEST(CellAlignedScores, CellsOutsideEitherMaskCountAsCosineZero) {
  // Query = template 0 on all 16 cells; template 0's mask keeps 8: 2 * 8 / (16 + 8) = 2 / 3.
  const std::vector<float> maps = RandomMaps(1, 2);
  std::vector<uint8_t> mask(kCells, 0);
  for (int p = 0; p < 8; ++p) mask[p] = 1;
  const TemplateIndex index(FeatureMapsView{maps.data(), 1, kDim, kGrid}, mask, GridOptions());
  const std::vector<uint8_t> query_mask(kCells, 1);
  EXPECT_NEAR(CellAlignedScores(index, FeatureMapsView{maps.data(), 1, kDim, kGrid}, query_mask)[0], 2.0 / 3.0, 1e-5);
  // With an empty query mask no cell is shared: 0.
  EXPECT_EQ(CellAlignedScores(index, FeatureMapsView{maps.data(), 1, kDim, kGrid}, std::vector<uint8_t>(kCells, 0))[0],
            0.f);
}

TEST(CellAlignedScores, NegativeCosinesCountAsZero) {
  std::vector<float> maps = RandomMaps(1, 3);
  std::vector<float> negated = maps;
  for (float& v : negated) v = -v;
  const TemplateIndex index(FeatureMapsView{maps.data(), 1, kDim, kGrid}, std::vector<uint8_t>(kCells, 1),
                            GridOptions());
  EXPECT_EQ(CellAlignedScores(index, FeatureMapsView{negated.data(), 1, kDim, kGrid}, std::vector<uint8_t>(kCells, 1))[0],
            0.f);
}

TEST(CellAlignedScores, RejectsAQueryOfAnotherShape) {
  const std::vector<float> maps = RandomMaps(1, 4);
  const TemplateIndex index(FeatureMapsView{maps.data(), 1, kDim, kGrid}, std::vector<uint8_t>(kCells, 1),
                            GridOptions());
  const std::vector<float> wide = RandomMaps(1, 5);
  EXPECT_THROW(CellAlignedScores(index, FeatureMapsView{wide.data(), 1, kDim - 1, kGrid}, std::vector<uint8_t>(kCells, 1)),
               Error);
  EXPECT_THROW(CellAlignedScores(index, FeatureMapsView{maps.data(), 1, kDim, kGrid}, std::vector<uint8_t>(kCells - 1, 1)),
               Error);
}

}  // namespace
}  // namespace gigapose
