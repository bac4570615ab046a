// bf16 against fp32 with the shipped model: the measurement behind the weight file's "inference_dtype" (the
// networks run in bfloat16 by default only where they agree with float32; docs/MODEL.md "Precision").
//
// Both precisions onboard the shipped example object (icosphere level 0, 42 templates, to keep the test short)
// and estimate the same queries: 16 synthetic scenes of it (random rotation, distance and intrinsics, shaded
// light, noise background; render/synthetic_scene.h) and the real LM-O example image. "Agree" means, fixed
// before measuring:
//   - features: over the templates' foreground patches, the cosine between the fp32 and the bf16 F_ae feature
//     (L2-normalised) is >= 0.99 on average (bf16 keeps 8 mantissa bits, ~0.4 % per product) and >= 0.9 for
//     99 % of the patches;
//   - retrieval: the bf16 top-1 template is among the fp32 top-5 for >= 90 % of the queries (near-ties between
//     neighbouring views may swap the top-1 itself);
//   - pose: of the queries where both choose the same template, >= 80 % have rotations within 5 degrees and
//     translations within 5 % of the fp32 distance (RANSAC's winner among near-equal hypotheses may change with
//     the predicted scales and angles); at least half of the queries must choose the same template, so that this
//     is measured on most of them.
// Measured when written (2026-12-17): cosine mean 0.99975, 1st percentile 0.99916; bf16 top-1 in the fp32 top-5
// for 16 / 17 queries, the same top-1 for 14, of which 12 with the same pose (the two others 6 and 11 degrees
// apart). Against the ground truth neither precision is better on these queries (errors printed); accuracy at
// scale is eval-model's (docs/MODEL.md). The figures are printed so that the log shows the margins.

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

std::unique_ptr<PoseEstimator> MakeEstimator(bool bf16) {
  PoseEstimatorOptions options;
  options.weights = JoinPaths(testing::SourceDir(), "models/gigapose-lite.gpw");
  options.network.bf16 = bf16;
  options.network.force_fp32 = !bf16;  // fp32 even if the file recommends bf16
  options.onboarding.render.level = 0;
  options.onboarding.show_progress = false;
  options.query_rotations = 1;         // the networks' agreement, not the test-time options'
  options.canonical_inplane = 0;
  options.coarse_improvements = 0;
  return PoseEstimator::Create(options);
}

TEST(PrecisionAgreement, Bf16AgreesWithFp32OnTheShippedModel) {
  const std::string weights = JoinPaths(testing::SourceDir(), "models/gigapose-lite.gpw");
  ASSERT_TRUE(FileExists(weights)) << weights;
  const ExampleImage example = LoadExampleImage(JoinPaths(testing::SourceDir(), "examples/lmo_obj5"));
  const std::vector<testing::ExampleQuery> queries = testing::ExampleQueries(example, 16);

  std::unique_ptr<PoseEstimator> fp32 = MakeEstimator(false);
  std::unique_ptr<PoseEstimator> bf16 = MakeEstimator(true);
  const TemplateBank bank32 = fp32->Onboard(example.mesh, example.mesh_path);
  const TemplateBank bank16 = bf16->Onboard(example.mesh, example.mesh_path);
  ASSERT_EQ(bank32.num_templates, bank16.num_templates);
  ASSERT_EQ(bank32.ae_dim, bank16.ae_dim);
  ASSERT_EQ(bank32.patch_masks, bank16.patch_masks);  // rendering does not depend on the precision

  // Features: cosine per foreground patch.
  std::vector<double> cosines;
  const int dim = bank32.ae_dim;
  for (int n = 0; n < bank32.num_templates; ++n) {
    const float* a = bank32.AeFeatures(n);
    const float* b = bank16.AeFeatures(n);
    for (int p = 0; p < 256; ++p) {
      if (!bank32.PatchMask(n)[p]) continue;
      double ab = 0, aa = 0, bb = 0;
      for (int k = 0; k < dim; ++k) {
        ab += double(a[k * 256 + p]) * b[k * 256 + p];
        aa += double(a[k * 256 + p]) * a[k * 256 + p];
        bb += double(b[k * 256 + p]) * b[k * 256 + p];
      }
      cosines.push_back(ab / std::sqrt(std::max(aa * bb, 1e-30)));
    }
  }
  ASSERT_FALSE(cosines.empty());
  double mean_cosine = 0;
  for (double c : cosines) mean_cosine += c / cosines.size();
  std::sort(cosines.begin(), cosines.end());
  const double p01_cosine = cosines[cosines.size() / 100];
  std::printf("F_ae templates: %zu foreground patches, cosine(fp32, bf16) mean %.5f, 1st percentile %.5f, min %.5f\n",
              cosines.size(), mean_cosine, p01_cosine, cosines.front());
  EXPECT_GE(mean_cosine, 0.99);
  EXPECT_GE(p01_cosine, 0.9);

  // Retrieval and pose.
  int in_top5 = 0, same_template = 0, pose_agrees = 0, total = 0;
  for (size_t q = 0; q < queries.size(); ++q) {
    const EstimateReport r32 = fp32->Estimate(queries[q].rgb, queries[q].detection, queries[q].camera, bank32);
    const EstimateReport r16 = bf16->Estimate(queries[q].rgb, queries[q].detection, queries[q].camera, bank16);
    ASSERT_FALSE(r32.hypotheses.empty() || r16.hypotheses.empty()) << "query " << q;
    ++total;
    const PoseHypothesis& h32 = r32.hypotheses[0];
    const PoseHypothesis& h16 = r16.hypotheses[0];
    auto gt_deg = [&](const PoseHypothesis& h) {
      return GeodesicDistance(h.cam_from_obj.rotation, queries[q].cam_from_obj.rotation) * 180.0 / M_PI;
    };
    std::printf("query %2zu: rotation error against GT fp32 %.1f deg, bf16 %.1f deg\n", q, gt_deg(h32), gt_deg(h16));
    const bool top5 = std::any_of(r32.hypotheses.begin(), r32.hypotheses.end(),
                                  [&](const PoseHypothesis& h) { return h.template_id == h16.template_id; });
    in_top5 += top5;
    if (h32.template_id != h16.template_id) {
      std::printf("query %2zu: top-1 template fp32 %d, bf16 %d (%s the fp32 top-5)\n", q, h32.template_id,
                  h16.template_id, top5 ? "in" : "NOT in");
      continue;
    }
    ++same_template;
    const double rotation_deg =
        GeodesicDistance(h32.cam_from_obj.rotation, h16.cam_from_obj.rotation) * 180.0 / M_PI;
    const double translation =
        (h32.cam_from_obj.translation - h16.cam_from_obj.translation).norm() / h32.cam_from_obj.translation.norm();
    std::printf("query %2zu: template %d, rotation differs by %.2f deg, translation by %.2f %%\n", q, h32.template_id,
                rotation_deg, 100 * translation);
    pose_agrees += rotation_deg < 5.0 && translation < 0.05;
  }
  std::printf("%d queries: bf16 top-1 in the fp32 top-5 %d, same top-1 %d, same top-1 and pose within 5 deg / 5 %% %d\n",
              total, in_top5, same_template, pose_agrees);
  EXPECT_GE(in_top5, 0.9 * total);
  EXPECT_GE(pose_agrees, 0.8 * same_template);
  EXPECT_GE(same_template, total / 2);
}

}  // namespace
}  // namespace gigapose
