// NetworkOptions::inter_op (the default) against one forward at a time over both intra-op threads, with the
// shipped model: onboarding and the estimates must not change. With inter-op the networks split a call's images
// over single-threaded workers, and PoseEstimator computes crop 0's F_ae and F_ist beside the angle search and
// each pass's F_ist beside its F_ae (EncodeCrops).
//
// Each way onboards the shipped example object (icosphere level 0, 42 templates, to keep the test short)
// and estimate the real LM-O example image and 6 synthetic scenes of it, with the file's recommendations (the
// angle search, a canonical crop), with angle_search_keep_crop0 off, and with 4 query crops instead of the
// search (each setting's estimators using the banks). Expected, fixed before measuring: the same template features within 1e-2 (one bf16 rounding step:
// nn/gigapose_networks_test's InterOpGivesTheFeaturesOfOneForward), and per query the same search angles, the
// same hypotheses (templates, inlier counts) with scores within 1e-4 and poses within 0.01 degree and 0.01 mm.
// Measured when written (AMD EPYC, bf16): everything bitwise equal. The largest differences are printed.

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "gigapose/bop/example_image.h"
#include "gigapose/geometry/rotation.h"
#include "gigapose/pipeline/example_queries_testing.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

std::unique_ptr<PoseEstimator> MakeEstimator(bool inter_op, const PoseEstimatorOptions& base) {
  PoseEstimatorOptions options = base;
  options.weights = JoinPaths(testing::SourceDir(), "models/gigapose-lite.gpw");
  options.network.num_threads = 2;  // two workers even on a one-core machine
  options.network.inter_op = inter_op;
  options.onboarding.render.level = 0;
  options.onboarding.show_progress = false;
  return PoseEstimator::Create(options);
}

double MaxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) m = std::max(m, std::abs(double(a[i]) - double(b[i])));
  return m;
}

TEST(InterOpAgreement, OnboardingAndEstimatesAreThoseOfOneForwardAtATime) {
  const ExampleImage example = LoadExampleImage(JoinPaths(testing::SourceDir(), "examples/lmo_obj5"));
  const std::vector<testing::ExampleQuery> queries = testing::ExampleQueries(example, 6);
  PoseEstimatorOptions recommended, without_crop0, four_crops;
  without_crop0.angle_search_keep_crop0 = false;
  four_crops.angle_search = 0;
  four_crops.query_rotations = 4;
  const std::pair<const char*, PoseEstimatorOptions> settings[] = {
      {"the file's recommendations", recommended}, {"angle_search_keep_crop0 off", without_crop0},
      {"4 query crops", four_crops}};
  // Onboarding (with the angle search's index), once per way.
  const TemplateBank bank_serial = MakeEstimator(false, recommended)->Onboard(example.mesh, example.mesh_path);
  const TemplateBank bank_inter = MakeEstimator(true, recommended)->Onboard(example.mesh, example.mesh_path);
  const double ae = MaxAbsDiff(bank_serial.ae_features, bank_inter.ae_features);
  const double ist = MaxAbsDiff(bank_serial.ist_features, bank_inter.ist_features);
  std::printf("template features: max |diff| F_ae %.3g, F_ist %.3g\n", ae, ist);
  EXPECT_LE(ae, 1e-2);
  EXPECT_LE(ist, 1e-2);
  for (const auto& [name, options] : settings) {
    std::unique_ptr<PoseEstimator> serial = MakeEstimator(false, options);
    std::unique_ptr<PoseEstimator> inter = MakeEstimator(true, options);
    ASSERT_EQ(serial->backend().ConcurrentTasks(), 1);
    ASSERT_EQ(inter->backend().ConcurrentTasks(), 2);
    double score = 0, rotation_deg = 0, translation_mm = 0;
    for (size_t q = 0; q < queries.size(); ++q) {
      const testing::ExampleQuery& query = queries[q];
      const EstimateReport a = serial->Estimate(query.rgb, query.detection, query.camera, bank_serial);
      const EstimateReport b = inter->Estimate(query.rgb, query.detection, query.camera, bank_inter);
      EXPECT_EQ(a.angle_search_deg, b.angle_search_deg) << name << ", query " << q;
      ASSERT_EQ(a.hypotheses.size(), b.hypotheses.size()) << name << ", query " << q;
      for (size_t h = 0; h < a.hypotheses.size(); ++h) {
        const PoseHypothesis& x = a.hypotheses[h];
        const PoseHypothesis& y = b.hypotheses[h];
        EXPECT_EQ(x.template_id, y.template_id) << name << ", query " << q << ", hypothesis " << h;
        EXPECT_EQ(x.num_inliers, y.num_inliers) << name << ", query " << q << ", hypothesis " << h;
        score = std::max(score, std::abs(double(x.score) - y.score));
        rotation_deg = std::max(
            rotation_deg, GeodesicDistance(x.cam_from_obj.rotation, y.cam_from_obj.rotation) * 180.0 / M_PI);
        translation_mm = std::max(translation_mm, (x.cam_from_obj.translation - y.cam_from_obj.translation).norm());
      }
      EXPECT_LE(MaxAbsDiff(a.query_ae_features, b.query_ae_features), 1e-2) << name << ", query " << q;
    }
    std::printf("%s, %zu queries: scores %.3g, rotations %.3g deg, translations %.3g mm at most apart\n", name,
                queries.size(), score, rotation_deg, translation_mm);
    EXPECT_LE(score, 1e-4) << name;
    EXPECT_LE(rotation_deg, 0.01) << name;
    EXPECT_LE(translation_mm, 0.01) << name;
  }
}

}  // namespace
}  // namespace gigapose
