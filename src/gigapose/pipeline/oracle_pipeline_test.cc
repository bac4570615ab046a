// The geometric chain of GigaPose (retrieval, one-correspondence RANSAC, 6D recovery), proven on synthetic renders
// with the oracle feature backend (oracle_backend.h): surface-coordinate features and ground-truth scale/in-plane.
// Queries are NOT template views: uniformly random rotations (so random in-plane rotation), random distance,
// off-centre positions, intrinsics other than K_T.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <set>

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

// The speed paths do not change the results: F_ae calls of 1, 4 (the unshifted crop in a middle pass, a last pass
// of one) or 25 crops, and the render (and unshifted-crop F_ae) shared by the verification of a coarse pose and
// the first iteration of its refinement, give bit-identical refined poses, iterations and verification terms.
TEST(PoseRefiner, CropsPerPassAndSharedRendersGiveIdenticalResults) {
  const TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(80, 50, 30));
  const double diameter = MeshDiameter(mesh.vertices);
  auto backend = std::make_shared<OracleBackend>(diameter);
  PoseEstimatorOptions options;
  options.onboarding.show_progress = false;
  auto estimator = PoseEstimator::Create(options, backend);
  const TemplateBank bank = estimator->Onboard(mesh, "box");
  const SyntheticScene scene = RenderSyntheticScene(mesh, diameter, SyntheticSceneOptions(), 7);
  Detection detection;
  detection.mask = scene.mask;
  backend->SetQuery(scene.xyz, scene.cam_from_obj);
  const EstimateReport coarse = estimator->Estimate(scene.rgb, detection, scene.camera, bank);
  ASSERT_TRUE(coarse.success) << coarse.failure_reason;
  ASSERT_GE(coarse.hypotheses.size(), 2u);
  const cv::Mat mask = RefinementMask(detection, scene.rgb.size());

  RefinementOptions refine;
  refine.hypotheses = 2;
  // The reference: a refiner used once per call (nothing shared between calls), one F_ae pass of all 25 crops.
  refine.crops_per_pass = 25;
  std::vector<RefinementReport> alone;
  std::vector<Verification> coarse_alone;
  for (int h = 0; h < 2; ++h) {
    const Rigid3d& pose = coarse.hypotheses[h].cam_from_obj;
    alone.push_back(PoseRefiner(mesh, *backend, refine).Refine(coarse, scene.camera, pose));
    coarse_alone.push_back(PoseRefiner(mesh, *backend, refine)
                               .Verify(coarse, mask, scene.camera, pose, coarse.hypotheses[h].num_inliers));
  }
  ASSERT_TRUE(alone[0].refined) << alone[0].stop_reason;
  for (int per_pass : {1, 4, 25}) {
    refine.crops_per_pass = per_pass;
    PoseRefiner refiner(mesh, *backend, refine);
    const MultiHypothesisReport multi = refiner.RefineHypotheses(coarse, mask, scene.camera);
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
      const Verification refined = PoseRefiner(mesh, *backend, refine)
          .Verify(coarse, mask, scene.camera, r.cam_from_obj, r.iterations.back().inliers);
      ExpectSameVerification(multi.candidates[h].verification, refined, what);
    }
  }
  refine.crops_per_pass = 0;
  EXPECT_THROW(PoseRefiner(mesh, *backend, refine), gigapose::Error);
}

// Estimator options of the small-object tests below: no progress bar, icosphere level 0 (42 views are enough).
PoseEstimatorOptions QuickOnboardingOptions() {
  PoseEstimatorOptions options;
  options.onboarding.show_progress = false;
  options.onboarding.render.level = 0;
  return options;
}

TEST(PoseEstimator, RejectsBadDetections) {
  const TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(80, 50, 30));
  auto backend = std::make_shared<OracleBackend>(MeshDiameter(mesh.vertices));
  PoseEstimatorOptions options = QuickOnboardingOptions();
  auto estimator = PoseEstimator::Create(options, backend);
  const TemplateBank bank = estimator->Onboard(mesh);
  const cv::Mat rgb(480, 640, CV_8UC3, cv::Scalar::all(0));
  const CameraIntrinsics camera(600, 600, 320, 240, 640, 480);
  auto expect_error = [&](const Detection& detection, const std::string& text, const CameraIntrinsics& cam) {
    try {
      estimator->Estimate(rgb, detection, cam, bank);
      ADD_FAILURE() << "no error for: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
  };
  backend->SetQuery(cv::Mat::zeros(480, 640, CV_32FC3), Rigid3d(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 500)));
  Detection empty_mask;
  empty_mask.mask = cv::Mat::zeros(480, 640, CV_8U);
  expect_error(empty_mask, "mask is empty", camera);
  Detection wrong_size;
  wrong_size.mask = cv::Mat::ones(100, 100, CV_8U);
  expect_error(wrong_size, "differs from the image size", camera);
  Detection outside;
  outside.box_xywh = cv::Rect2d(700, 10, 50, 50);
  expect_error(outside, "outside", camera);
  Detection box_only;
  box_only.box_xywh = cv::Rect2d(10, 10, 50, 50);
  expect_error(box_only, "fy must be positive", CameraIntrinsics(600, 0, 320, 240));
  // A detection of nothing (black image, no object coordinates): no correspondences -> failed, with a reason.
  const EstimateReport report = estimator->Estimate(rgb, box_only, camera, bank);
  EXPECT_FALSE(report.success);
  EXPECT_FALSE(report.failure_reason.empty());
}

TEST(PoseEstimator, RefusesABankMadeWithOtherFeatures) {
  const TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(80, 50, 30));
  auto backend = std::make_shared<OracleBackend>(MeshDiameter(mesh.vertices));
  PoseEstimatorOptions options = QuickOnboardingOptions();
  auto estimator = PoseEstimator::Create(options, backend);
  TemplateBank bank = estimator->Onboard(mesh);
  bank.features_id = "0123456789abcdef";
  Detection detection;
  detection.box_xywh = cv::Rect2d(10, 10, 50, 50);
  try {
    estimator->Estimate(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(0)), detection,
                        CameraIntrinsics(600, 600, 320, 240), bank);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("re-run `gigapose onboard`"), std::string::npos) << e.what();
  }
}

// The angle search needs F_ae on a coarser grid, which only the network backend has: the oracle refuses, at
// onboarding and at a detection, naming itself and the option; bad angle-search options are refused naming the
// value.
TEST(PoseEstimator, AngleSearchRefusesABackendWithoutGridFeaturesAndBadOptions) {
  const TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(80, 50, 30));
  auto backend = std::make_shared<OracleBackend>(MeshDiameter(mesh.vertices));
  PoseEstimatorOptions options = QuickOnboardingOptions();
  options.onboarding.keep_crop_png = true;
  options.angle_search = 16;
  const auto expect_refused = [](const std::function<void()>& run, const std::string& what) {
    try {
      run();
      ADD_FAILURE() << "the oracle ran an angle search: " << what;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("'oracle'"), std::string::npos) << what << ": " << e.what();
      EXPECT_NE(std::string(e.what()).find("angle_search"), std::string::npos) << what << ": " << e.what();
    }
  };
  // Onboarding builds the search index, so it refuses; so does a detection on a bank made without the search.
  expect_refused([&] { PoseEstimator::Create(options, backend)->Onboard(mesh); }, "onboarding");
  PoseEstimatorOptions without = options;
  without.angle_search = 0;
  const TemplateBank bank = PoseEstimator::Create(without, backend)->Onboard(mesh);
  Detection detection;
  detection.box_xywh = cv::Rect2d(200, 150, 120, 100);
  expect_refused([&] {
    PoseEstimator::Create(options, backend)->Estimate(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(90)), detection,
                                                      CameraIntrinsics(600, 600, 320, 240), bank);
  }, "a detection");
  for (const auto& [field, value] : std::vector<std::pair<std::string, int>>{{"angle_search", 1},
                                                                             {"angle_search", 65},
                                                                             {"angle_search_crops", 0},
                                                                             {"angle_search_grid", 3},
                                                                             {"angle_search_views", -1}}) {
    PoseEstimatorOptions bad;
    if (field == "angle_search") bad.angle_search = value;
    if (field == "angle_search_crops") bad.angle_search_crops = value;
    if (field == "angle_search_grid") bad.angle_search_grid = value;
    if (field == "angle_search_views") bad.angle_search_views = value;
    try {
      bad.Check();
      ADD_FAILURE() << field << " " << value << " was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(field + " must be"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("got " + std::to_string(value)), std::string::npos) << e.what();
    }
  }
}

// The oracle, counting the crops each network is asked to encode.
class CountingOracle : public OracleBackend {
 public:
  using OracleBackend::OracleBackend;
  std::vector<float> AeFeatures(const std::vector<CropInput>& crops) override {
    ae_crops += static_cast<int>(crops.size());
    return OracleBackend::AeFeatures(crops);
  }
  std::vector<float> IstFeatures(const std::vector<CropInput>& crops) override {
    ist_crops += static_cast<int>(crops.size());
    return OracleBackend::IstFeatures(crops);
  }
  int ae_crops = 0, ist_crops = 0;
};

// The canonical second pass (canonical_inplane = N) adds one crop for each of the first N distinct in-plane angles
// of the hypotheses and encodes only those: F_ae runs once per crop in all, F_ist at most once per crop.
TEST(PoseEstimator, CanonicalPassEncodesOnlyTheCropsItAdds) {
  const TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(80, 50, 30));
  auto backend = std::make_shared<CountingOracle>(MeshDiameter(mesh.vertices));
  PoseEstimatorOptions options = QuickOnboardingOptions();
  options.query_rotations = 4;
  options.canonical_inplane = 3;
  auto estimator = PoseEstimator::Create(options, backend);
  EXPECT_EQ(estimator->canonical_crops(), 3);
  const TemplateBank bank = estimator->Onboard(mesh);
  auto renderer = Renderer::Create(RendererOptions());
  renderer->AddMesh(0, mesh);
  std::mt19937 rng(5);
  for (int i = 0; i < 6; ++i) {
    const SyntheticScene scene = RenderSyntheticScene(*renderer, 0, MeshDiameter(mesh.vertices),
                                                      SyntheticSceneOptions(), rng);
    Detection detection;
    detection.mask = scene.mask;
    backend->SetQuery(scene.xyz, scene.cam_from_obj);
    backend->ae_crops = backend->ist_crops = 0;
    const EstimateReport report = estimator->Estimate(scene.rgb, detection, scene.camera, bank);
    EXPECT_GE(report.query_rotations, 5);
    EXPECT_LE(report.query_rotations, 4 + 3);
    EXPECT_EQ(backend->ae_crops, report.query_rotations) << "scene " << i;
    EXPECT_LE(backend->ist_crops, report.query_rotations) << "scene " << i;
  }
}

// CountingOracle with F_ae on a coarser grid (constant unit features: every template scores alike, so the search
// picks angle 0), counting its crops and the grids asked for.
class GridCountingOracle : public CountingOracle {
 public:
  using CountingOracle::CountingOracle;
  std::vector<float> AeFeaturesOnGrid(const std::vector<CropInput>& crops, int grid) override {
    grid_crops += static_cast<int>(crops.size());
    grids.insert(grid);
    return std::vector<float>(crops.size() * AeDim() * grid * grid, 1.f / std::sqrt(static_cast<float>(AeDim())));
  }
  int grid_crops = 0;
  std::set<int> grids;
};

// The angle search's index (angle_search_views templates x angle_search angles) is built at onboarding and timed
// there, kept for the bank (Prepare builds nothing more), built once for a copy (another bank), and a detection
// encodes one crop on the coarse grid, then crop 0 and the canonical crop at full resolution (the search's angle
// is 0, crop 0 itself). At most kMaxCachedBanks banks' indices are kept.
TEST(PoseEstimator, AngleSearchIndexIsBuiltAtOnboardingAndADetectionSearchesOneCrop) {
  const TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(80, 50, 30));
  auto backend = std::make_shared<GridCountingOracle>(MeshDiameter(mesh.vertices));
  PoseEstimatorOptions options = QuickOnboardingOptions();
  options.angle_search = 8;
  options.angle_search_views = 10;
  options.angle_search_grid = 10;
  options.canonical_inplane = 1;
  auto estimator = PoseEstimator::Create(options, backend);
  OnboardingReport onboarding;
  const TemplateBank bank = estimator->Onboard(mesh, "", &onboarding);
  EXPECT_EQ(backend->grid_crops, 10 * 8);
  EXPECT_EQ(backend->grids, std::set<int>{10});
  EXPECT_GT(onboarding.search_index_seconds, 0);
  EXPECT_GE(onboarding.total_seconds, onboarding.search_index_seconds + onboarding.ae_seconds);
  estimator->Prepare(bank);
  EXPECT_EQ(backend->grid_crops, 10 * 8);
  const TemplateBank copy = bank;
  estimator->Prepare(copy);
  estimator->Prepare(copy);
  EXPECT_EQ(backend->grid_crops, 2 * 10 * 8);
  const SyntheticScene scene = RenderSyntheticScene(mesh, MeshDiameter(mesh.vertices), SyntheticSceneOptions(), 7);
  Detection detection;
  detection.mask = scene.mask;
  backend->SetQuery(scene.xyz, scene.cam_from_obj);
  backend->grid_crops = backend->ae_crops = 0;
  const EstimateReport report = estimator->Estimate(scene.rgb, detection, scene.camera, bank);
  EXPECT_EQ(backend->grid_crops, 1);
  EXPECT_EQ(report.angle_search_deg, std::vector<double>{0.0});
  EXPECT_EQ(report.query_rotations, 2);
  EXPECT_EQ(backend->ae_crops, 2);
  // The cache keeps the banks used last: after one more than it holds, the first of them is built again, the last
  // is not.
  const int n = PoseEstimator::kMaxCachedBanks + 1;
  const std::vector<TemplateBank> more(n, bank);
  backend->grid_crops = 0;
  for (const TemplateBank& b : more) estimator->Prepare(b);
  EXPECT_EQ(backend->grid_crops, n * 10 * 8);
  estimator->Prepare(more.back());
  EXPECT_EQ(backend->grid_crops, n * 10 * 8);
  estimator->Prepare(more.front());
  EXPECT_EQ(backend->grid_crops, (n + 1) * 10 * 8);
}

// The oracle, recommending what a weight file may (the canonical pass, the coarse improvements).
class RecommendingOracle : public OracleBackend {
 public:
  using OracleBackend::OracleBackend;
  int RecommendedCanonicalInplane() const override { return 2; }
  bool RecommendedCoarseImprovements() const override { return true; }
};

// -1 (the default) follows the backend's recommendation; 0 and 1 override it; the reference's backend (the oracle)
// recommends nothing, so the defaults are the reference's.
TEST(PoseEstimator, InferenceSettingsFollowTheBackendUnlessSet) {
  auto recommending = std::make_shared<RecommendingOracle>(100.0);
  PoseEstimatorOptions options;
  const auto follows = PoseEstimator::Create(options, recommending);
  EXPECT_EQ(follows->canonical_crops(), 2);
  EXPECT_TRUE(follows->coarse_options().ransac.refine_translation);
  EXPECT_TRUE(follows->coarse_options().recovery.correct_off_axis);
  options.canonical_inplane = 0;
  options.coarse_improvements = 0;
  const auto off = PoseEstimator::Create(options, recommending);
  EXPECT_EQ(off->canonical_crops(), 0);
  EXPECT_FALSE(off->coarse_options().ransac.refine_translation);
  EXPECT_FALSE(off->coarse_options().recovery.correct_off_axis);
  const auto reference = PoseEstimator::Create(PoseEstimatorOptions(), std::make_shared<OracleBackend>(100.0));
  EXPECT_EQ(reference->canonical_crops(), 0);
  EXPECT_EQ(reference->query_rotations(), 1);
  EXPECT_FALSE(reference->coarse_options().ransac.refine_translation);
  EXPECT_FALSE(reference->coarse_options().recovery.correct_off_axis);
  options.coarse_improvements = 1;
  options.coarse.recovery.correct_off_axis = false;
  const auto on = PoseEstimator::Create(options, std::make_shared<OracleBackend>(100.0));
  EXPECT_TRUE(on->coarse_options().ransac.refine_translation);
  EXPECT_TRUE(on->coarse_options().recovery.correct_off_axis);
  options.coarse_improvements = 2;
  try {
    options.Check();
    ADD_FAILURE() << "coarse_improvements 2 was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("coarse_improvements must be -1"), std::string::npos) << e.what();
  }
}

// A bank freed and another allocated at the same address (eval-model's loop over objects) must not be searched
// with the old bank's index: the second object's estimate equals a fresh estimator's.
TEST(PoseEstimator, NewBankAtTheAddressOfAnOldOneGetsItsOwnIndex) {
  const TriangleMesh box_a = MakeBoxMesh(Eigen::Vector3f(80, 50, 30));
  const TriangleMesh box_b = MakeBoxMesh(Eigen::Vector3f(30, 90, 60));
  auto backend = std::make_shared<OracleBackend>(MeshDiameter(box_b.vertices));
  PoseEstimatorOptions options = QuickOnboardingOptions();
  auto estimator = PoseEstimator::Create(options, backend);
  TemplateBank bank = estimator->Onboard(box_a);
  const TemplateBank bank_b = estimator->Onboard(box_b);
  ASSERT_EQ(bank.ae_features.size(), bank_b.ae_features.size());

  auto renderer = Renderer::Create(RendererOptions());
  renderer->AddMesh(0, box_b);
  std::mt19937 rng(7);
  const SyntheticScene scene = RenderSyntheticScene(*renderer, 0, MeshDiameter(box_b.vertices),
                                                    SyntheticSceneOptions(), rng);
  Detection detection;
  detection.mask = scene.mask;
  backend->SetQuery(scene.xyz, scene.cam_from_obj);
  estimator->Estimate(scene.rgb, detection, scene.camera, bank);  // indexes box A at bank.ae_features.data()

  // Box B's bank in the storage of box A's features (the same address, as a reallocation can give).
  const float* address = bank.ae_features.data();
  std::vector<float> storage = std::move(bank.ae_features);
  bank = bank_b;
  std::copy(bank_b.ae_features.begin(), bank_b.ae_features.end(), storage.begin());
  bank.ae_features = std::move(storage);
  ASSERT_EQ(bank.ae_features.data(), address);

  const EstimateReport reused = estimator->Estimate(scene.rgb, detection, scene.camera, bank);
  auto fresh_estimator = PoseEstimator::Create(options, backend);
  const EstimateReport fresh = fresh_estimator->Estimate(scene.rgb, detection, scene.camera, bank_b);
  ASSERT_EQ(reused.hypotheses.size(), fresh.hypotheses.size());
  for (size_t k = 0; k < fresh.hypotheses.size(); ++k) {
    EXPECT_EQ(reused.hypotheses[k].template_id, fresh.hypotheses[k].template_id) << "hypothesis " << k;
    EXPECT_EQ(reused.hypotheses[k].score, fresh.hypotheses[k].score) << "hypothesis " << k;
  }
}

}  // namespace
}  // namespace gigapose
