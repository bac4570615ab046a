// PoseEstimator's contract, with the oracle feature backend (oracle_backend.h) on small box meshes: bad detections
// and banks refused, which crops each pass encodes (the canonical pass, the angle search's index and its one coarse
// crop), the index caches, and the inference settings a backend recommends.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include "gigapose/geometry/sim2.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/pipeline/oracle_backend.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/render/synthetic_scene.h"
#include "gigapose/util/check.h"

namespace gigapose {
namespace {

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
  PoseEstimatorOptions bad_scoring;
  bad_scoring.angle_search_scoring = "cells";
  try {
    bad_scoring.Check();
    ADD_FAILURE() << "angle_search_scoring 'cells' was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("angle_search_scoring must be 'patch' or 'cell', got 'cells'"),
              std::string::npos)
        << e.what();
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
  options.canonical_reuse_deg = 0;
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

// canonical_reuse_deg: the best hypothesis of the first pass adds its canonical crop only when its canonical angle
// lies at least that far from the crop it came from (compared with a first pass alone: canonical_inplane = 0);
// with no crop added there is no second pass, so the report is the first pass's.
TEST(PoseEstimator, CanonicalPassAddsNoCropForAHypothesisAlreadySeenCanonically) {
  const TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(80, 50, 30));
  auto backend = std::make_shared<CountingOracle>(MeshDiameter(mesh.vertices));
  PoseEstimatorOptions first_only = QuickOnboardingOptions();
  first_only.query_rotations = 4;  // crops 90 degrees apart: canonical angles up to 45 degrees from their crop
  first_only.canonical_inplane = 0;
  PoseEstimatorOptions reuse = first_only;
  reuse.canonical_inplane = 1;
  reuse.canonical_reuse_deg = 20;
  auto first_pass = PoseEstimator::Create(first_only, backend);
  auto estimator = PoseEstimator::Create(reuse, backend);
  const TemplateBank bank = estimator->Onboard(mesh);
  auto renderer = Renderer::Create(RendererOptions());
  renderer->AddMesh(0, mesh);
  std::mt19937 rng(11);
  int added = 0, reused = 0;
  for (int i = 0; i < 10; ++i) {
    const SyntheticScene scene = RenderSyntheticScene(*renderer, 0, MeshDiameter(mesh.vertices),
                                                      SyntheticSceneOptions(), rng);
    Detection detection;
    detection.mask = scene.mask;
    backend->SetQuery(scene.xyz, scene.cam_from_obj);
    const EstimateReport first = first_pass->Estimate(scene.rgb, detection, scene.camera, bank);
    ASSERT_FALSE(first.hypotheses.empty()) << "scene " << i;
    const PoseHypothesis& best = first.hypotheses[0];
    const double from_crop_deg = std::abs(std::remainder(
        -SimilarityAngle(best.query_crop_from_template_crop) * 180.0 / M_PI - best.query_rotation_deg, 360.0));
    backend->ae_crops = 0;
    const EstimateReport report = estimator->Estimate(scene.rgb, detection, scene.camera, bank);
    if (from_crop_deg >= reuse.canonical_reuse_deg) {
      ++added;
      EXPECT_EQ(report.query_rotations, 5) << "scene " << i << ": " << from_crop_deg << " deg from its crop";
      EXPECT_EQ(backend->ae_crops, 5) << "scene " << i;
    } else {
      ++reused;
      EXPECT_EQ(report.query_rotations, 4) << "scene " << i << ": " << from_crop_deg << " deg from its crop";
      EXPECT_EQ(backend->ae_crops, 4) << "scene " << i;
      EXPECT_EQ(report.hypotheses[0].template_id, best.template_id) << "scene " << i;
      EXPECT_EQ(report.hypotheses[0].score, best.score) << "scene " << i;
    }
  }
  // Both cases occur among these scenes.
  EXPECT_GT(added, 0);
  EXPECT_GT(reused, 0);
  for (double bad_value : {-1.0, 181.0}) {
    PoseEstimatorOptions bad;
    bad.canonical_reuse_deg = bad_value;
    try {
      bad.Check();
      ADD_FAILURE() << "canonical_reuse_deg " << bad_value << " was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("canonical_reuse_deg must be in [0, 180] degrees"), std::string::npos)
          << e.what();
    }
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
  options.canonical_reuse_deg = 0;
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

// GridCountingOracle whose coarse grid makes one entry of the angle search's index (in the order it encodes them,
// angle-major: entry k * views + v is view v rotated by k steps) the query's match: that entry and every crop
// encoded after the index (the queries) get unit features along one axis, the other entries along another.
class PickingGridOracle : public GridCountingOracle {
 public:
  PickingGridOracle(double diameter_mm, int index_entries, int winner)
      : GridCountingOracle(diameter_mm), index_entries_(index_entries), winner_(winner) {}
  std::vector<float> AeFeaturesOnGrid(const std::vector<CropInput>& crops, int grid) override {
    GridCountingOracle::AeFeaturesOnGrid(crops, grid);
    const size_t map = static_cast<size_t>(AeDim()) * grid * grid;
    std::vector<float> out(crops.size() * map, 0.f);
    for (size_t i = 0; i < crops.size(); ++i, ++encoded_) {
      const int axis = encoded_ == winner_ || encoded_ >= index_entries_ ? 0 : 1;
      std::fill_n(out.begin() + i * map + axis * grid * grid, grid * grid, 1.f);
    }
    return out;
  }

 private:
  int index_entries_, winner_, encoded_ = 0;
};

// angle_search_keep_crop0 = false: when the search chooses another angle, crop 0 stays the detection's frame but is
// neither encoded nor searched, so no hypothesis comes from it and the report holds no crop-0 features; true (the
// default) searches it beside the chosen crop. When the search chooses angle 0, crop 0 is the chosen crop either way.
TEST(PoseEstimator, AngleSearchWithoutCropZeroSearchesOnlyTheChosenCrops) {
  const TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(80, 50, 30));
  const double diameter = MeshDiameter(mesh.vertices);
  const SyntheticScene scene = RenderSyntheticScene(mesh, diameter, SyntheticSceneOptions(), 7);
  Detection detection;
  detection.mask = scene.mask;
  // 8 angles x 10 views; entry 3 * 10 + 4 (view 4 rotated by 3 steps of 45 degrees) wins: the query is turned back
  // by 5 steps, 225 degrees.
  for (const auto& [winner, keep] : std::vector<std::pair<int, bool>>{{34, false}, {34, true}, {4, false}}) {
    const std::string what = "winner " + std::to_string(winner) + ", keep_crop0 " + std::to_string(keep);
    auto backend = std::make_shared<PickingGridOracle>(diameter, 80, winner);
    PoseEstimatorOptions options = QuickOnboardingOptions();
    options.angle_search = 8;
    options.angle_search_views = 10;
    options.angle_search_grid = 10;
    options.angle_search_keep_crop0 = keep;
    options.canonical_inplane = 1;
    auto estimator = PoseEstimator::Create(options, backend);
    const TemplateBank bank = estimator->Onboard(mesh);
    backend->SetQuery(scene.xyz, scene.cam_from_obj);
    backend->ae_crops = 0;
    const EstimateReport report = estimator->Estimate(scene.rgb, detection, scene.camera, bank);
    ASSERT_FALSE(report.hypotheses.empty()) << what;
    const bool chose_crop0 = winner < 10;
    EXPECT_EQ(report.angle_search_deg, std::vector<double>{chose_crop0 ? 0.0 : 225.0}) << what;
    const bool searched_crop0 = keep || chose_crop0;
    EXPECT_EQ(backend->ae_crops, report.query_rotations - (searched_crop0 ? 0 : 1)) << what;
    EXPECT_EQ(report.query_ae_features.size(), searched_crop0 ? static_cast<size_t>(backend->AeDim()) * 256 : 0u)
        << what;
    if (!searched_crop0) {
      for (const PoseHypothesis& h : report.hypotheses) {
        EXPECT_FALSE(h.detection_crop_from_query_crop.isIdentity()) << what << ": a hypothesis from crop 0";
      }
    }
  }
}

// The oracle, recommending what a weight file may (the canonical pass, the coarse improvements) and running as
// bf16 networks would.
class RecommendingOracle : public OracleBackend {
 public:
  using OracleBackend::OracleBackend;
  int RecommendedCanonicalInplane() const override { return 2; }
  bool RecommendedCoarseImprovements() const override { return true; }
  bool RunsInBf16() const override { return true; }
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
  // The similarities are fp32 by default (similarity.bf16 is not read), bf16 with similarity_bf16 1, and with -1
  // as the networks run.
  EXPECT_FALSE(follows->similarity_options().bf16) << "bf16 networks, similarity_bf16 0";
  EXPECT_FALSE(reference->similarity_options().bf16);
  PoseEstimatorOptions precision;
  precision.similarity.bf16 = true;
  EXPECT_FALSE(PoseEstimator::Create(precision, recommending)->similarity_options().bf16);
  precision.similarity_bf16 = -1;
  EXPECT_TRUE(PoseEstimator::Create(precision, recommending)->similarity_options().bf16);
  EXPECT_FALSE(PoseEstimator::Create(precision, std::make_shared<OracleBackend>(100.0))->similarity_options().bf16);
  precision.similarity_bf16 = 1;
  EXPECT_TRUE(PoseEstimator::Create(precision, std::make_shared<OracleBackend>(100.0))->similarity_options().bf16);
  precision.similarity_bf16 = 2;
  EXPECT_THROW(precision.Check(), Error);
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
