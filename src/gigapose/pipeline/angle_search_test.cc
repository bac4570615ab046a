#include "gigapose/pipeline/angle_search.h"

#include <cmath>
#include <stdexcept>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace gigapose {
namespace {

using ::testing::DoubleEq;
using ::testing::ElementsAre;

TEST(SelectAngleSearchPeaks, OnePeakIsTheBestStep) {
  EXPECT_THAT(SelectAngleSearchPeaks({0.1f, 0.5f, 0.9f, 0.2f}, 1), ElementsAre(2));
}

TEST(SelectAngleSearchPeaks, PeaksSkipTheNeighboursOfATakenStep) {
  // Steps 3 and 4 are one peak (4 is next to 3), so the second peak is step 0.
  const std::vector<float> score = {0.6f, 0.1f, 0.2f, 0.9f, 0.8f, 0.3f, 0.0f, 0.1f};
  EXPECT_THAT(SelectAngleSearchPeaks(score, 2), ElementsAre(3, 0));
}

TEST(SelectAngleSearchPeaks, NeighboursAreCyclic) {
  // Step 7 is next to step 0, so the second peak is step 2.
  const std::vector<float> score = {0.9f, 0.1f, 0.3f, 0.1f, 0.1f, 0.1f, 0.1f, 0.8f};
  EXPECT_THAT(SelectAngleSearchPeaks(score, 2), ElementsAre(0, 2));
}

TEST(SelectAngleSearchPeaks, FewerPeaksThanAskedWhenEveryStepIsNearOne) {
  EXPECT_THAT(SelectAngleSearchPeaks({0.2f, 0.9f, 0.4f}, 2), ElementsAre(1));
}

TEST(SelectAngleSearchPeaks, TiesGoToTheLowerStep) {
  EXPECT_THAT(SelectAngleSearchPeaks({0.5f, 0.5f, 0.5f, 0.5f, 0.5f}, 2), ElementsAre(0, 2));
}

TEST(SelectAngleSearchPeaks, RefusesBadArguments) {
  EXPECT_THROW(SelectAngleSearchPeaks({}, 1), std::exception);
  EXPECT_THROW(SelectAngleSearchPeaks({0.5f}, 0), std::exception);
}

// 4 angles x 2 views: step 1's second view scores best, so the query is turned back by 3 steps (270 degrees);
// with 2 peaks the next is step 3 (step 0 and 2 are next to step 1), turned back by 1 step.
TEST(AngleSearchCropAngles, EachStepScoresAsItsBestViewAndIsTurnedBack) {
  const std::vector<float> entries = {0.2f, 0.3f, 0.1f, 0.9f, 0.4f, 0.2f, 0.6f, 0.1f};
  EXPECT_THAT(AngleSearchCropAngles(entries, 4, 1), ElementsAre(DoubleEq(1.5 * M_PI)));
  EXPECT_THAT(AngleSearchCropAngles(entries, 4, 2), ElementsAre(DoubleEq(1.5 * M_PI), DoubleEq(0.5 * M_PI)));
  EXPECT_THAT(AngleSearchCropAngles({0.9f, 0.1f, 0.2f, 0.3f}, 2, 1), ElementsAre(DoubleEq(0.0)));
  EXPECT_THROW(AngleSearchCropAngles(entries, 3, 1), std::exception);
  EXPECT_THROW(AngleSearchCropAngles({}, 4, 1), std::exception);
}

}  // namespace
}  // namespace gigapose
