// The geometric chain of GigaPose (retrieval, one-correspondence RANSAC, 6D recovery), proven on synthetic renders
// with the oracle feature backend (oracle_backend.h): surface-coordinate features and ground-truth scale/in-plane.
// Queries are NOT template views: uniformly random rotations (so random in-plane rotation), random distance,
// off-centre positions, intrinsics other than K_T.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "gigapose/eval/pose_error.h"
#include "gigapose/geometry/rotation.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/pipeline/oracle_backend.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/pose_refiner.h"
#include "gigapose/render/synthetic_scene.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/statistics.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// The YCB-V meshes of ../shared/data/models/ycbv (33 MB, not in the repository): the OraclePipeline tests skip,
// naming them, when they are absent.
constexpr const char* kYcbv = "data/models/ycbv";

TriangleMesh LoadYcbvModel(const std::string& name) {
  MeshLoadOptions options;
  options.units = MeshUnits::kMetres;  // google_16k OBJ files are in metres
  TriangleMesh mesh = LoadMesh(testing::SharedPath("data/models/ycbv/" + name + "/textured.obj"), options);
  // The BOP ycbv frame is bbox-centred (../shared/data/README.md).
  const Eigen::Vector3f centre = (mesh.MinCorner() + mesh.MaxCorner()) / 2;
  mesh.Transform(1.0f, -centre);
  return mesh;
}

struct OracleRun {
  int cases = 0;
  int passed = 0;   // MSSD < 0.1 diameter and MSPD < 10 px
  int rotation_within_2deg = 0;
  std::vector<double> mssd_over_d, mspd, rotation_deg;
};

struct OracleProtocol {
  int level = 1;                       // template level (1 = the reference's 162 views)
  bool improvements = false;           // refine_translation + correct_off_axis (off = the reference)
  bool at_template_viewpoints = false; // queries seen from a template viewpoint (random in-plane, on the axis)
  bool refine = false;                 // PoseRefiner on the top hypothesis (not in the reference)
};

OracleRun RunOracleCases(const std::string& model, int cases, uint32_t seed, const OracleProtocol& protocol) {
  const TriangleMesh mesh = LoadYcbvModel(model);
  const double diameter = MeshDiameter(mesh.vertices);
  auto backend = std::make_shared<OracleBackend>(diameter);
  PoseEstimatorOptions options;
  options.onboarding.show_progress = false;
  options.onboarding.render.level = protocol.level;
  options.coarse.ransac.refine_translation = protocol.improvements;
  options.coarse.recovery.correct_off_axis = protocol.improvements;
  auto estimator = PoseEstimator::Create(options, backend);
  const TemplateBank bank = estimator->Onboard(mesh, model);
  std::unique_ptr<PoseRefiner> refiner;
  if (protocol.refine) refiner = std::make_unique<PoseRefiner>(mesh, estimator->backend());

  auto renderer = Renderer::Create(RendererOptions());
  renderer->AddMesh(0, mesh);
  const Eigen::Matrix3Xd points = VerticesAsMatrix(mesh);
  const std::vector<SymmetryTransform> identity(1);

  std::mt19937 rng(seed);
  SyntheticSceneOptions scene_options;
  if (protocol.at_template_viewpoints) scene_options.max_offset_px = 0;
  OracleRun run;
  for (int i = 0; i < cases; ++i) {
    SyntheticScene scene = RenderSyntheticScene(*renderer, 0, diameter, scene_options, rng);
    if (protocol.at_template_viewpoints) {
      // Re-render from a template viewpoint with a random in-plane rotation, at the same distance and camera.
      const int view = static_cast<int>(rng() % bank.poses.size());
      const double inplane = std::uniform_real_distribution<double>(0, 2 * M_PI)(rng);
      const Eigen::Vector3d t(0, 0, scene.cam_from_obj.translation.norm());
      const Rigid3d pose(RotationZ(inplane) * bank.poses[view].rotation, t);
      RenderRequest request;
      request.xyz = true;
      CameraIntrinsics camera = scene.camera;
      const RenderResult result = renderer->Render({{0, pose}}, camera, request);
      scene.rgb = result.rgb;
      scene.mask = result.ForegroundMask();
      scene.xyz = result.xyz;
      scene.cam_from_obj = pose;
    }
    Detection detection;
    detection.mask = scene.mask;
    backend->SetQuery(scene.xyz, scene.cam_from_obj);  // the oracle's ground truth of this query
    const EstimateReport report = estimator->Estimate(scene.rgb, detection, scene.camera, bank);
    ++run.cases;
    if (!report.success) {
      run.mssd_over_d.push_back(1e9);
      run.mspd.push_back(1e9);
      run.rotation_deg.push_back(180);
      continue;
    }
    Rigid3d est = report.hypotheses[0].cam_from_obj;
    if (refiner) est = refiner->Refine(report, scene.camera, est).cam_from_obj;
    const Rigid3d& gt = scene.cam_from_obj;
    const double mssd = Mssd(est.rotation, est.translation, gt.rotation, gt.translation, points, identity);
    const double mspd =
        Mspd(est.rotation, est.translation, gt.rotation, gt.translation, scene.camera.K(), points, identity);
    run.mssd_over_d.push_back(mssd / diameter);
    run.mspd.push_back(mspd);
    run.rotation_deg.push_back(GeodesicDistance(est.rotation, gt.rotation) * 180 / M_PI);
    if (run.rotation_deg.back() < 2.0) ++run.rotation_within_2deg;
    if (mssd < 0.1 * diameter && mspd < 10.0) ++run.passed;
  }
  return run;
}

OracleRun RunTwoObjects(const OracleProtocol& protocol, const char* name) {
  OracleRun total;
  for (const auto& [model, seed] : std::vector<std::pair<std::string, uint32_t>>{{"006_mustard_bottle", 11},
                                                                                 {"035_power_drill", 12}}) {
    const OracleRun run = RunOracleCases(model, 50, seed, protocol);
    std::printf("[oracle %s] %s: %d/%d pass (MSSD < 0.1 d and MSPD < 10 px), median MSSD/d %.4f, median MSPD %.2f px, "
                "median rotation error %.2f deg\n",
                name, model.c_str(), run.passed, run.cases, Median(run.mssd_over_d), Median(run.mspd),
                Median(run.rotation_deg));
    total.cases += run.cases;
    total.passed += run.passed;
    total.rotation_within_2deg += run.rotation_within_2deg;
    total.mssd_over_d.insert(total.mssd_over_d.end(), run.mssd_over_d.begin(), run.mssd_over_d.end());
    total.rotation_deg.insert(total.rotation_deg.end(), run.rotation_deg.begin(), run.rotation_deg.end());
  }
  return total;
}

// Queries seen from a template viewpoint (random in-plane rotation, random distance, other intrinsics than K_T):
// retrieval must find that template and RANSAC + recovery must give its rotation back (in-plane included).
// The translation keeps the method's own error: templates are rendered at 400 mm whatever the object size, so
// their perspective differs from the query's (~1-2 m here) and a 2D similarity cannot absorb it (median MSSD
// ~0.05 d even with the exact rotation); the pass rate is therefore a measured floor, not 95 %.
TEST(OraclePipeline, RecoversInplaneRotatedTemplateViewpoints) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kYcbv);
  OracleProtocol protocol;
  protocol.at_template_viewpoints = true;
  const OracleRun run = RunTwoObjects(protocol, "template viewpoints, reference");
  EXPECT_EQ(run.cases, 100);
  EXPECT_GE(run.rotation_within_2deg, 95) << run.rotation_within_2deg << " of 100 within 2 deg";
  EXPECT_LT(Median(run.rotation_deg), 0.5);
  EXPECT_LT(Median(run.mssd_over_d), 0.07);
  EXPECT_GE(run.passed, 70) << "passed " << run.passed << " of " << run.cases;
}

// The protocol: uniformly random rotations, random distance, off-centre positions, other intrinsics.
// With 162 templates (16 deg apart) the reference's coarse pose keeps the out-of-plane discretisation error
// (up to ~9 deg, median ~5 deg, which alone is MSSD ~0.05 d), and its on-axis approximation adds the off-centre
// angle; the measured pass rates (docs/BENCHMARKS.md "Geometric chain (oracle)") are the regression floors here.
TEST(OraclePipeline, RandomPosesReferenceChain) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kYcbv);
  const OracleRun run = RunTwoObjects(OracleProtocol(), "reference, level 1");
  EXPECT_EQ(run.cases, 100);
  EXPECT_GE(run.passed, 40) << "passed " << run.passed << " of " << run.cases;
  EXPECT_LT(Median(run.mssd_over_d), 0.12);
  EXPECT_LT(Median(run.rotation_deg), 8.0);
}

TEST(OraclePipeline, RandomPosesWithImprovementsAndLevel2) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kYcbv);
  OracleProtocol protocol;
  protocol.level = 2;
  protocol.improvements = true;
  const OracleRun run = RunTwoObjects(protocol, "improved, level 2");
  EXPECT_EQ(run.cases, 100);
  EXPECT_GE(run.passed, 65) << "passed " << run.passed << " of " << run.cases;
}

// The protocol with the render-and-match refiner (pose_refiner.h, not in the reference) after the
// reference chain: the refiner removes the template discretisation, perspective and on-axis errors that bound the
// coarse stage above.
TEST(OraclePipeline, RandomPosesReferenceChainThenRefiner) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kYcbv);
  OracleProtocol protocol;
  protocol.refine = true;
  const OracleRun run = RunTwoObjects(protocol, "reference + refiner, level 1");
  EXPECT_EQ(run.cases, 100);
  EXPECT_GE(run.passed, 95) << "passed " << run.passed << " of " << run.cases;
}

TEST(PoseRefiner, RejectsBadOptionsAndReportsWithoutQueryFeatures) {
  const TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(80, 50, 30));
  OracleBackend backend(MeshDiameter(mesh.vertices));
  RefinementOptions bad;
  bad.iterations = -1;
  EXPECT_THROW(PoseRefiner(mesh, backend, bad), gigapose::Error);
  bad = RefinementOptions();
  bad.hypotheses = 0;
  EXPECT_THROW(PoseRefiner(mesh, backend, bad), gigapose::Error);
  bad = RefinementOptions();
  bad.verification.mask_weight = bad.verification.feature_weight = bad.verification.inlier_weight = 0;
  EXPECT_THROW(PoseRefiner(mesh, backend, bad), gigapose::Error);
  bad = RefinementOptions();
  bad.min_inliers = 3;
  EXPECT_THROW(PoseRefiner(mesh, backend, bad), gigapose::Error);
  PoseRefiner refiner(mesh, backend);
  const Rigid3d pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 500));
  try {
    refiner.Refine(EstimateReport(), CameraIntrinsics(600, 600, 320, 240, 640, 480), pose);
    FAIL() << "no error for a report without query features";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no query features"), std::string::npos) << e.what();
  }
  EXPECT_THROW(refiner.Refine(EstimateReport(), CameraIntrinsics(600, 600, 320, 240), pose), gigapose::Error)
      << "a camera without the image size";
}

void ExpectSamePose(const Rigid3d& a, const Rigid3d& b, const std::string& what) {
  EXPECT_TRUE(a.rotation == b.rotation && a.translation == b.translation)
      << what << ": t " << a.translation.transpose() << " vs " << b.translation.transpose();
}

void ExpectSameVerification(const Verification& a, const Verification& b, const std::string& what) {
  EXPECT_EQ(a.mask_iou, b.mask_iou) << what;
  EXPECT_EQ(a.feature_agreement, b.feature_agreement) << what;
  EXPECT_EQ(a.inlier_ratio, b.inlier_ratio) << what;
  EXPECT_EQ(a.rendered_patches, b.rendered_patches) << what;
  EXPECT_EQ(a.score, b.score) << what;
}

// A coarse estimate (the reference's options) of the 80 x 50 x 30 mm box in synthetic scene `seed`, with the
// oracle backend: what the refiner tests below refine.
struct BoxCoarseEstimate {
  explicit BoxCoarseEstimate(int seed)
      : mesh(MakeBoxMesh(Eigen::Vector3f(80, 50, 30))),
        backend(std::make_shared<OracleBackend>(MeshDiameter(mesh.vertices))),
        scene(RenderSyntheticScene(mesh, MeshDiameter(mesh.vertices), SyntheticSceneOptions(), seed)) {
    PoseEstimatorOptions options;
    options.onboarding.show_progress = false;
    auto estimator = PoseEstimator::Create(options, backend);
    const TemplateBank bank = estimator->Onboard(mesh, "box");
    detection.mask = scene.mask;
    backend->SetQuery(scene.xyz, scene.cam_from_obj);
    coarse = estimator->Estimate(scene.rgb, detection, scene.camera, bank);
  }
  TriangleMesh mesh;
  std::shared_ptr<OracleBackend> backend;
  SyntheticScene scene;
  Detection detection;
  EstimateReport coarse;
};

// A report without crop 0's F_ae (the estimator skipped crop 0: PoseEstimatorOptions::angle_search_keep_crop0)
// is refined and verified as the same report with them: the refiner computes them from the report's query crop.
// A report with neither fails, naming what is missing.
TEST(PoseRefiner, ComputesTheQueryFeaturesAReportLacks) {
  const BoxCoarseEstimate box(3);
  const EstimateReport& coarse = box.coarse;
  ASSERT_TRUE(coarse.success) << coarse.failure_reason;
  EstimateReport without = coarse;
  without.query_ae_features.clear();
  const cv::Mat mask = RefinementMask(box.detection, box.scene.rgb.size());
  const Rigid3d& pose = coarse.hypotheses[0].cam_from_obj;
  const RefinementReport with_features = PoseRefiner(box.mesh, *box.backend).Refine(coarse, box.scene.camera, pose);
  PoseRefiner refiner(box.mesh, *box.backend);
  const RefinementReport computed = refiner.Refine(without, box.scene.camera, pose);
  ASSERT_TRUE(with_features.refined) << with_features.stop_reason;
  ExpectSamePose(computed.cam_from_obj, with_features.cam_from_obj, "refined");
  ASSERT_EQ(computed.iterations.size(), with_features.iterations.size());
  for (size_t i = 0; i < computed.iterations.size(); ++i) {
    EXPECT_EQ(computed.iterations[i].matches, with_features.iterations[i].matches) << "iteration " << i;
    EXPECT_EQ(computed.iterations[i].inliers, with_features.iterations[i].inliers) << "iteration " << i;
  }
  const int inliers = coarse.hypotheses[0].num_inliers;
  const Verification verified =
      PoseRefiner(box.mesh, *box.backend).Verify(coarse, mask, box.scene.camera, pose, inliers);
  ExpectSameVerification(refiner.Verify(without, mask, box.scene.camera, pose, inliers), verified, "verified");
  without.query_crop_rgb = cv::Mat();
  try {
    PoseRefiner(box.mesh, *box.backend).Refine(without, box.scene.camera, pose);
    FAIL() << "no error for a report without query features or crop";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("neither query features nor a 224x224 query crop"), std::string::npos)
        << e.what();
  }
}

// The speed paths do not change the results: F_ae calls of 1, 4 (the unshifted crop in a middle pass, a last pass
// of one) or 25 crops, and the render (and unshifted-crop F_ae) shared by the verification of a coarse pose and
// the first iteration of its refinement, give bit-identical refined poses, iterations and verification terms.
TEST(PoseRefiner, CropsPerPassAndSharedRendersGiveIdenticalResults) {
  const BoxCoarseEstimate box(7);
  const EstimateReport& coarse = box.coarse;
  ASSERT_TRUE(coarse.success) << coarse.failure_reason;
  ASSERT_GE(coarse.hypotheses.size(), 2u);
  const cv::Mat mask = RefinementMask(box.detection, box.scene.rgb.size());

  RefinementOptions refine;
  refine.hypotheses = 2;
  // The reference: a refiner used once per call (nothing shared between calls), one F_ae pass of all 25 crops.
  refine.crops_per_pass = 25;
  std::vector<RefinementReport> alone;
  std::vector<Verification> coarse_alone;
  for (int h = 0; h < 2; ++h) {
    const Rigid3d& pose = coarse.hypotheses[h].cam_from_obj;
    alone.push_back(PoseRefiner(box.mesh, *box.backend, refine).Refine(coarse, box.scene.camera, pose));
    coarse_alone.push_back(PoseRefiner(box.mesh, *box.backend, refine)
                               .Verify(coarse, mask, box.scene.camera, pose, coarse.hypotheses[h].num_inliers));
  }
  ASSERT_TRUE(alone[0].refined) << alone[0].stop_reason;
  for (int per_pass : {1, 4, 25}) {
    refine.crops_per_pass = per_pass;
    PoseRefiner refiner(box.mesh, *box.backend, refine);
    const MultiHypothesisReport multi = refiner.RefineHypotheses(coarse, mask, box.scene.camera);
    ASSERT_EQ(multi.candidates.size(), 2u);
    for (int h = 0; h < 2; ++h) {
      const std::string what = "crops_per_pass " + std::to_string(per_pass) + ", hypothesis " + std::to_string(h);
      const RefinementReport& r = multi.candidates[h].refinement;
      ExpectSamePose(r.cam_from_obj, alone[h].cam_from_obj, what);
      ASSERT_EQ(r.iterations.size(), alone[h].iterations.size()) << what;
      for (size_t i = 0; i < r.iterations.size(); ++i) {
        EXPECT_EQ(r.iterations[i].matches, alone[h].iterations[i].matches) << what;
        EXPECT_EQ(r.iterations[i].inliers, alone[h].iterations[i].inliers) << what;
        EXPECT_EQ(r.iterations[i].mean_inlier_error_px, alone[h].iterations[i].mean_inlier_error_px) << what;
      }
      ExpectSameVerification(multi.candidates[h].coarse_verification, coarse_alone[h], what + " (coarse)");
      if (!r.refined || multi.candidates[h].rejected) continue;
      // The refined pose verified again by a refiner that shares nothing.
      const Verification refined = PoseRefiner(box.mesh, *box.backend, refine)
          .Verify(coarse, mask, box.scene.camera, r.cam_from_obj, r.iterations.back().inliers);
      ExpectSameVerification(multi.candidates[h].verification, refined, what);
    }
  }
  refine.crops_per_pass = 0;
  EXPECT_THROW(PoseRefiner(box.mesh, *box.backend, refine), gigapose::Error);
}

}  // namespace
}  // namespace gigapose
