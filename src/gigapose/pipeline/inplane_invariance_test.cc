// In-plane invariance of the retrieval with the shipped model: queries are the model's own templates of the
// shipped example object (every 8th of 162), rotated in-plane about the object centre by 0..337.5 degrees in steps
// of 22.5 (image and mask). The top-1 retrieved template must lie within 20 degrees of the source view.
//
// The shipped F_ae alone (query_rotations = 1, the reference) is not invariant (262 / 336). What the commands run,
// the weight file's recommendation (PoseEstimatorOptions::angle_search over 16 angles among rotated templates, then
// crop 0, the best angle's crop and canonical_inplane's one crop rotated back by the first pass's in-plane angle), is
// held to issue 12's bar: >= 90 % overall and >= 80 % at every angle. So are the file's earlier setting (4 in-plane
// rotated query crops + the canonical crop) and one crop + the canonical crop. 8 crops without the canonical pass
// (version 2's first recommendation) reach 302 / 336, 16-18 of 21 at the 22.5-degree offsets between the crops; that
// test holds what is reached (>= 85 %, >= 70 % per angle), with room for bf16 rounding on other CPUs.

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "gigapose/geometry/template_poses.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/render/template_renderer.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// Hits (top-1 within 20 degrees) and queries over the rotated templates, with `query_rotations` crops.
struct Hits {
  int hits = 0, total = 0;
  std::vector<int> hits_by_angle, total_by_angle;  // per angle 0, 22.5, ..., 337.5 degrees
};

constexpr int kNumAngles = 16;
constexpr double kAngleStepDeg = 360.0 / kNumAngles;

// The shipped weights and the example object's template bank and renders, made once for all the tests (the bank
// depends on the weights only, not on the query settings).
struct Shipped {
  std::string weights;
  TemplateBank bank;
  TemplateSet templates;  // the onboarding views (flat light, K_T, 400 mm)
};

const Shipped& ShippedExample() {
  static const Shipped* shipped = [] {
    auto* s = new Shipped;
    s->weights = JoinPaths(testing::SourceDir(), "models/gigapose-lite.gpw");
    const std::string mesh_path = JoinPaths(testing::SourceDir(), "examples/lmo_obj5/obj_000005.ply");
    PoseEstimatorOptions options;
    options.weights = s->weights;
    options.onboarding.show_progress = false;
    MeshLoadOptions load;
    load.units = MeshUnits::kMillimetres;
    const TriangleMesh mesh = LoadMesh(mesh_path, load);
    s->bank = PoseEstimator::Create(options)->Onboard(mesh, mesh_path);
    s->templates = RenderTemplates(mesh);
    return s;
  }();
  return *shipped;
}

// query_rotations / canonical_inplane / angle_search / angle_search_scoring as in PoseEstimatorOptions (0 / -1 /
// -1 = the weight file's recommendation; angle_search 0 = off; an empty scoring = the option's default).
Hits RetrieveRotatedTemplates(int query_rotations, int canonical_inplane, int angle_search,
                              const std::string& angle_search_scoring = "") {
  const Shipped& shipped = ShippedExample();
  PoseEstimatorOptions options;
  if (!angle_search_scoring.empty()) options.angle_search_scoring = angle_search_scoring;
  options.weights = shipped.weights;
  options.query_rotations = query_rotations;
  options.canonical_inplane = canonical_inplane;
  options.angle_search = angle_search;
  std::unique_ptr<PoseEstimator> estimator = PoseEstimator::Create(options);
  const TemplateBank& bank = shipped.bank;
  const TemplateSet& templates = shipped.templates;
  const CameraIntrinsics& camera = templates.camera;
  int hits = 0, total = 0;
  std::vector<int> hits_by_angle(kNumAngles, 0), total_by_angle(kNumAngles, 0);
  for (size_t view = 0; view < templates.views.size(); view += 8) {
    const TemplateView& t = templates.views[view];
    cv::Mat rgb, alpha;
    cv::cvtColor(t.rgba, rgb, cv::COLOR_RGBA2RGB);
    cv::extractChannel(t.rgba, alpha, 3);
    for (int k = 0; k < kNumAngles; ++k) {
      const double angle_deg = kAngleStepDeg * k;
      // About the projection of the object origin (the principal point: templates look at the origin).
      const cv::Mat rotation = cv::getRotationMatrix2D(cv::Point2f(static_cast<float>(camera.cx),
                                                                   static_cast<float>(camera.cy)), angle_deg, 1.0);
      Detection detection;
      cv::Mat query;
      cv::warpAffine(rgb, query, rotation, rgb.size(), cv::INTER_LINEAR);
      cv::warpAffine(alpha, detection.mask, rotation, alpha.size(), cv::INTER_NEAREST);
      if (cv::countNonZero(detection.mask) == 0) continue;
      const EstimateReport report = estimator->Estimate(query, detection, camera, bank);
      EXPECT_FALSE(report.hypotheses.empty()) << "view " << view << " at " << angle_deg << " deg";
      if (report.hypotheses.empty()) continue;
      // The rotated image is the template view rotated about the optical axis: the same viewing direction.
      const double error = ViewingAngleDeg(bank.poses[report.hypotheses[0].template_id].rotation,
                                           t.cam_from_obj.rotation);
      hits += error < 20.0;
      hits_by_angle[k] += error < 20.0;
      ++total;
      ++total_by_angle[k];
    }
  }
  for (int k = 0; k < kNumAngles; ++k) {
    std::printf("  %5.1f deg: %d / %d within 20 deg\n", kAngleStepDeg * k, hits_by_angle[k], total_by_angle[k]);
  }
  if (estimator->angle_search() > 0) {
    std::printf("angle search over %d angles + %d canonical: %d / %d within 20 deg\n", estimator->angle_search(),
                estimator->canonical_crops(), hits, total);
  } else {
    std::printf("query crops per detection: %d + %d canonical: %d / %d within 20 deg\n", estimator->query_rotations(),
                estimator->canonical_crops(), hits, total);
  }
  return {hits, total, hits_by_angle, total_by_angle};
}

// At least `overall` of all rotated templates and `per_angle` of those at each angle retrieved within 20 degrees.
void ExpectRetrievedAtEveryAngle(const Hits& h, double overall, double per_angle) {
  EXPECT_GE(h.hits, overall * h.total) << h.hits << " of " << h.total << " rotated templates retrieved within 20 deg";
  for (size_t k = 0; k < h.hits_by_angle.size(); ++k) {
    EXPECT_GE(h.hits_by_angle[k], per_angle * h.total_by_angle[k]) << "at " << kAngleStepDeg * k << " deg";
  }
}

// What the commands run: the shipped weight file's recommendation (the angle search over 16 angles among the
// rotated templates, then crop 0, the best angle's crop and 1 canonical crop; docs/MODEL.md). Issue 12's bar: >= 90 %
// overall, and flat (>= 80 % at every angle; measured 2026-12-24, bf16: 334 / 336, 20-21 of 21 at every angle).
TEST(InplaneInvariance, ShippedRecommendationRetrievesItsOwnTemplatesAtAnyAngle) {
  const Hits shipped = RetrieveRotatedTemplates(0, -1, -1);
  ASSERT_GT(shipped.total, 300);
  ExpectRetrievedAtEveryAngle(shipped, 0.9, 0.8);
}

// The same with the angle search's position-aware score (angle_search_scoring "cell", docs/MODEL.md "Session 20"):
// the same bar (measured 2026-12-25, bf16: 333 / 336, 20-21 of 21 at every angle).
TEST(InplaneInvariance, CellScoredAngleSearchRetrievesItsOwnTemplatesAtAnyAngle) {
  const Hits cell = RetrieveRotatedTemplates(0, -1, -1, "cell");
  ASSERT_GT(cell.total, 300);
  ExpectRetrievedAtEveryAngle(cell, 0.9, 0.8);
}

// The ring of 4 rotated query crops + 1 canonical crop (the file's recommendation before the angle search, what
// --angle_search 0 runs): the same bar (measured 2026-12-24, bf16: 327 / 336, 20-21 of 21 at every angle).
TEST(InplaneInvariance, FourQueryCropsAndACanonicalCropRetrieveItsOwnTemplatesAtAnyAngle) {
  const Hits ring = RetrieveRotatedTemplates(4, 1, 0);
  ASSERT_GT(ring.total, 300);
  ExpectRetrievedAtEveryAngle(ring, 0.9, 0.8);
}

// PoseEstimatorOptions::canonical_inplane with one crop: the first pass's in-plane angle undoes the rotation, and
// the second crop is retrieved near upright. The same bar (measured 2026-12-23, bf16: 324 / 336, 19-21 of 21).
TEST(InplaneInvariance, CanonicalSecondPassRetrievesItsOwnTemplatesAtAnyAngle) {
  const Hits canonical = RetrieveRotatedTemplates(1, 1, 0);
  ASSERT_GT(canonical.total, 300);
  ExpectRetrievedAtEveryAngle(canonical, 0.9, 0.8);
}

TEST(InplaneInvariance, BadInplaneOptionsAreRefusedNamingTheValue) {
  PoseEstimatorOptions options;
  options.canonical_inplane = 6;  // more canonical crops than the top-K (5) has hypotheses
  try {
    options.Check();
    ADD_FAILURE() << "canonical_inplane 6 was accepted";
  } catch (const gigapose::Error& e) {
    EXPECT_NE(std::string(e.what()).find("canonical_inplane must be -1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("got 6"), std::string::npos) << e.what();
  }
  options.canonical_inplane = -2;
  EXPECT_THROW(options.Check(), gigapose::Error);
  options.canonical_inplane = 5;
  EXPECT_NO_THROW(options.Check());
}

// 8 rotated query crops without the canonical pass (version 2's first recommendation): >= 85 %, >= 70 % per angle.
TEST(InplaneInvariance, RotatedQueryCropsRetrieveItsOwnTemplatesAtAnyAngle) {
  const Hits rotated = RetrieveRotatedTemplates(8, 0, 0);
  ASSERT_GT(rotated.total, 200);
  // No angle below 70 % (measured 2026-12-23, bf16: 16-21 of 21).
  ExpectRetrievedAtEveryAngle(rotated, 0.85, 0.7);
  // The reference's single crop, for the record: fewer.
  const Hits one = RetrieveRotatedTemplates(1, 0, 0);
  EXPECT_LT(one.hits, rotated.hits) << "query_rotations 1: " << one.hits << ", 8: " << rotated.hits;
}

}  // namespace
}  // namespace gigapose
