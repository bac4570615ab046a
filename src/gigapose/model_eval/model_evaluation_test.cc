#include "gigapose/model_eval/model_evaluation.h"

#include <algorithm>
#include <cmath>
#include <functional>

#include <Eigen/Geometry>

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/nn/random_weights_testing.h"
#include "gigapose/model_eval/evaluation_objects.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

cv::Mat Disk(int radius) {
  cv::Mat mask = cv::Mat::zeros(480, 640, CV_8U);
  cv::circle(mask, {320, 240}, radius, 255, cv::FILLED);
  return mask;
}

TEST(DegradeMask, ReachesTheTargetIouForEveryKind) {
  const cv::Mat mask = Disk(80);
  std::mt19937_64 rng(5);
  for (MaskDegradation kind : {MaskDegradation::kErode, MaskDegradation::kDilate, MaskDegradation::kCut}) {
    for (double target : {0.9, 0.7, 0.5}) {
      double iou = 0;
      const cv::Mat out = DegradeMask(mask, target, kind, rng, &iou);
      EXPECT_NEAR(iou, target, 0.02) << MaskDegradationName(kind) << " at " << target;
      EXPECT_NEAR(MaskIou(out, mask), iou, 1e-12);
      const int inside = cv::countNonZero(out & mask), area = cv::countNonZero(out);
      if (kind == MaskDegradation::kDilate) {
        EXPECT_EQ(inside, cv::countNonZero(mask)) << "a dilation keeps the whole mask";
      } else {
        EXPECT_EQ(inside, area) << MaskDegradationName(kind) << " only removes pixels";
      }
    }
  }
  EXPECT_THROW(DegradeMask(cv::Mat::zeros(10, 10, CV_8U), 0.5, MaskDegradation::kErode, rng, nullptr), gigapose::Error);
  EXPECT_THROW(DegradeMask(mask, 0.0, MaskDegradation::kCut, rng, nullptr), gigapose::Error);
}

TEST(MaskIou, CountsIntersectionOverUnion) {
  cv::Mat a = cv::Mat::zeros(10, 10, CV_8U), b = a.clone();
  a(cv::Rect(0, 0, 4, 10)) = 255;  // 40 px
  b(cv::Rect(2, 0, 4, 10)) = 255;  // 40 px, 20 shared
  EXPECT_DOUBLE_EQ(MaskIou(a, b), 20.0 / 60.0);
  EXPECT_THROW(MaskIou(a, cv::Mat::zeros(5, 5, CV_8U)), gigapose::Error);
}

// End to end on random tiny networks (the numbers are meaningless; the structure and bounds are checked).
TEST(EvaluateModel, ReportsEveryConditionSweepAndFactorAndWritesItsFiles) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/models/ycbv");
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/lmo-mini/models");
  const std::string dir = testing::CreateTestDir();
  ModelEvaluationOptions options;
  options.estimator.weights = testing::WriteTinyRandomWeights(JoinPaths(dir, "tiny.gpw"));
  options.models_root = testing::SharedPath("data/models");
  options.object_sets = {"ycbv", "lmo=" + testing::SharedPath("data/lmo-mini/models")};
  options.max_objects_per_set = 1;
  options.queries_per_object = 1;
  options.distributions = {"uniform", "upright"};
  options.sweep_scenes_per_object = 1;
  options.sweep_angles_deg = {0, 90};
  options.mask_ious = {0.7};
  options.estimator.onboarding.render.level = 0;
  options.example_dir = JoinPaths(testing::SourceDir(), "examples/lmo_obj5");
  options.out_dir = JoinPaths(dir, "eval");
  options.progress_bar = false;
  options.estimator.query_rotations = 2;  // the estimator's settings reach it and the report names them
  options.estimator.canonical_inplane = 1;
  options.estimator.coarse.recovery.correct_off_axis = true;
  const ModelEvaluationReport report = EvaluateModel(options);
  EXPECT_EQ(report.query_rotations, 2);
  EXPECT_EQ(report.canonical_crops, 1);
  EXPECT_TRUE(report.correct_off_axis);
  EXPECT_FALSE(report.refine_translation);
  ASSERT_EQ(report.sets.size(), 2u);
  for (const auto& [set, conditions] : report.sets) {
    ASSERT_EQ(conditions.size(), 4u) << set;  // 2 distributions x (gt, iou_0.70)
    EXPECT_EQ(conditions[0].distribution, "uniform");
    EXPECT_EQ(conditions[0].condition, "gt");
    EXPECT_EQ(conditions[1].condition, "iou_0.70");
    EXPECT_EQ(conditions[2].distribution, "upright");
    EXPECT_DOUBLE_EQ(conditions[0].mean_iou, 1.0);
    EXPECT_NEAR(conditions[1].mean_iou, 0.7, 0.05);
    for (const ConditionMetrics& m : conditions) {
      EXPECT_EQ(m.num_queries, 1);
      EXPECT_GE(m.top5_accuracy, m.top1_accuracy);
      EXPECT_EQ(m.mssd_recall.size(), 10u);
      EXPECT_GE(m.ar_mssd, 0);
      EXPECT_LE(m.ar_mssd, 1);
      for (size_t k = 1; k < m.mssd_recall.size(); ++k) EXPECT_GE(m.mssd_recall[k], m.mssd_recall[k - 1]);
    }
    ASSERT_EQ(report.inplane_sweep.at(set).size(), 2u) << set;
    EXPECT_EQ(report.inplane_sweep.at(set)[1].num_queries, 1);
    EXPECT_FALSE(report.factors.at(set).empty());
    EXPECT_EQ(report.inplane_sweep_flatness.at(set).views, 1) << set;
  }
  // 2 sets x (2 distributions x 2 conditions + 2 sweep angles).
  EXPECT_EQ(report.queries.size(), 12u);
  for (const EvaluatedQuery& q : report.queries) {
    if (q.distribution == "sweep") {
      EXPECT_NEAR(q.inplane_deg, q.sweep_angle_deg, 3.0) << "the sweep sets the angle";
    }
    if (q.distribution == "upright") {
      EXPECT_LT(q.inplane_deg, 180.0);
    }
    EXPECT_GE(q.off_axis_deg, 0);
    EXPECT_GT(q.size_px, 0);
    // hypotheses.csv's rows: the estimate's hypotheses in order; the best of their view errors is best5's, and the
    // first's is the scored pose's.
    ASSERT_FALSE(q.hypotheses.empty());
    double best = 1e9;
    for (const EvaluatedHypothesis& h : q.hypotheses) {
      best = std::min(best, h.view_err);
      EXPECT_GE(h.silhouette_iou, 0);
      EXPECT_LE(h.silhouette_iou, 1);
    }
    EXPECT_DOUBLE_EQ(best, q.best5_view_err);
    if (q.success) EXPECT_DOUBLE_EQ(q.hypotheses[0].view_err, q.final_view_err);
  }
  ASSERT_EQ(report.real_images.size(), 1u);
  EXPECT_EQ(report.speed.num_objects, 2);  // one per set (the example is not timed)
  EXPECT_EQ(report.speed.num_detections, 2);
  EXPECT_GT(report.speed.estimate_ms, 0);
  for (const char* file :
       {"queries.csv", "hypotheses.csv", "report.json", "report.md", "mask_iou.png", "inplane.png"}) {
    EXPECT_TRUE(FileExists(JoinPaths(options.out_dir, file))) << file;
  }
  size_t hypotheses = 0;
  for (const EvaluatedQuery& q : report.queries) hypotheses += q.hypotheses.size();
  const std::string csv = ReadTextFile(JoinPaths(options.out_dir, "hypotheses.csv"));
  EXPECT_EQ(static_cast<size_t>(std::count(csv.begin(), csv.end(), '\n')), 1 + hypotheses) << "a header and a row each";
  const nlohmann::json json = ReadJsonFile(JoinPaths(options.out_dir, "report.json"));
  EXPECT_EQ(json["sets"]["ycbv"].size(), 4u);
  EXPECT_EQ(json["canonical_crops"], 1);
  EXPECT_EQ(json["inplane_sweep_flatness"]["ycbv"]["views"], 1);
  EXPECT_EQ(json["correct_off_axis"], true);
  EXPECT_EQ(json["similarity_bf16"], false) << "similarity_bf16 0 (the default): fp32 similarities";
  EXPECT_EQ(ReadTextFile(JoinPaths(options.out_dir, "report.md")).rfind(
                "Estimator: 2 query crop(s), 1 canonical crop(s), correct_off_axis, fp32 similarities.", 0),
            0u);
}

// Sweep rows of `views` views of one object at `angles`: view v succeeds at angle a when success(v, a).
std::vector<EvaluatedQuery> SweepRows(int views, const std::vector<double>& angles,
                                      const std::function<bool(int, size_t)>& success) {
  std::vector<EvaluatedQuery> rows;
  for (int v = 0; v < views; ++v) {
    for (size_t a = 0; a < angles.size(); ++a) {
      EvaluatedQuery r;
      r.set = "s", r.object = "obj", r.distribution = "sweep", r.query = v, r.sweep_angle_deg = angles[a];
      r.top1_view_err = success(v, a) ? 5.0 : 90.0;
      rows.push_back(r);
    }
  }
  return rows;
}

// Views that succeed at every angle or at none are flat whatever the noise: range 0, and so are the flat
// curve's range and the interval.
TEST(MeasureSweepFlatness, ViewsAlikeAtEveryAngleAreFlat) {
  const std::vector<double> angles = {0, 45, 90};
  const SweepFlatness f = MeasureSweepFlatness(SweepRows(20, angles, [](int v, size_t) { return v % 3 == 0; }), angles);
  EXPECT_EQ(f.views, 20);
  EXPECT_EQ(f.range_points, 0);
  EXPECT_EQ(f.flat_median_points, 0);
  EXPECT_EQ(f.flat_p95_points, 0);
  EXPECT_EQ(f.ci_lo_points, 0);
  EXPECT_EQ(f.ci_hi_points, 0);
}

// Every view right at 0 deg and wrong at 90 deg: a 100-point range, far above what the same views show with
// their outcomes permuted over the angles (each view then has one success at a random angle: the range is
// 2 |X - 25| / 50 points with X ~ Binomial(50, 1/2), median about 8, 95th percentile about 28).
TEST(MeasureSweepFlatness, AnAngleEffectStandsAboveTheFlatCurvesRange) {
  const std::vector<double> angles = {0, 90};
  const std::vector<EvaluatedQuery> rows = SweepRows(50, angles, [](int, size_t a) { return a == 0; });
  const SweepFlatness f = MeasureSweepFlatness(rows, angles);
  EXPECT_EQ(f.range_points, 100);
  EXPECT_EQ(f.ci_lo_points, 100);  // every resampled view has the same pattern
  EXPECT_EQ(f.ci_hi_points, 100);
  EXPECT_GT(f.flat_median_points, 0);
  EXPECT_LT(f.flat_median_points, 20);
  EXPECT_GT(f.flat_p95_points, f.flat_median_points);
  EXPECT_LT(f.flat_p95_points, 45);
  // Deterministic for one seed.
  const SweepFlatness g = MeasureSweepFlatness(rows, angles);
  EXPECT_EQ(g.flat_median_points, f.flat_median_points);
  EXPECT_EQ(g.flat_p95_points, f.flat_p95_points);
}

// A view missing an angle is left out, and rows of the other distributions are not sweep views.
TEST(MeasureSweepFlatness, CountsOnlyViewsRenderedAtEveryAngle) {
  const std::vector<double> angles = {0, 90};
  std::vector<EvaluatedQuery> rows = SweepRows(4, angles, [](int, size_t a) { return a == 0; });
  rows.pop_back();  // view 3 at 90 deg
  EvaluatedQuery uniform = rows.front();
  uniform.distribution = "uniform", uniform.query = 7;
  rows.push_back(uniform);
  const SweepFlatness f = MeasureSweepFlatness(rows, angles);
  EXPECT_EQ(f.views, 3);
  EXPECT_EQ(f.range_points, 100);
  EXPECT_EQ(MeasureSweepFlatness({}, angles).views, 0);
}

// A BOP models folder brings its symmetries (from models_eval when models/ lists none): LM-O object 10 (egg box)
// has a discrete one, so its symmetric GT pose scores zero error.
TEST(EvaluationObjects, BopFolderTakesTheSymmetriesOfModelsEval) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/lmo-mini/models_eval");
  const ObjectSetSpec spec = ParseObjectSetSpec("lmo=" + testing::SharedPath("data/lmo-mini/models"), "");
  EXPECT_EQ(spec.kind, "bop");
  const std::vector<EvalObject> objects = LoadObjectSet(spec);
  ASSERT_EQ(objects.size(), 8u);
  const EvalObject* egg_box = nullptr;
  for (const EvalObject& o : objects) {
    if (o.name == "obj_000010") egg_box = &o;
    EXPECT_GT(o.diameter_mm, 50) << o.name;
  }
  ASSERT_NE(egg_box, nullptr);
  ASSERT_EQ(egg_box->symmetries.size(), 2u);
  const Rigid3d gt(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 800));
  const SymmetryTransform& s = egg_box->symmetries[1];
  const Rigid3d symmetric(gt.rotation * s.R, gt.translation + gt.rotation * s.t);
  const CameraIntrinsics camera(600, 600, 320, 240, 640, 480);
  const PoseErrors with = ComputePoseErrors(symmetric, gt, egg_box->points, egg_box->diameter_mm, camera,
                                            egg_box->symmetries);
  const PoseErrors without = ComputePoseErrors(symmetric, gt, egg_box->points, egg_box->diameter_mm, camera);
  EXPECT_LT(with.mssd_mm, 1e-6);
  EXPECT_GT(without.mssd_mm, 50);
  EXPECT_THROW(ParseObjectSetSpec("kitchen", ""), gigapose::Error);
}

// The T-LESS CAD models of ../shared declare no symmetry (BOP evaluates every T-LESS object as symmetric): the
// one-colour objects get theirs from the geometry. Object 2 is a turned part (continuous about z), so its GT pose
// rotated about z by any angle scores zero error; without detection it scores the full rotation.
TEST(EvaluationObjects, OneColourObjectsOfASetWithoutSymmetriesGetDetectedOnes) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/models/tless");
  const ObjectSetSpec spec = ParseObjectSetSpec("tless", testing::SharedPath("data/models"));
  ObjectSetOptions options;
  options.max_objects = 1;
  const std::vector<EvalObject> detected = LoadObjectSet(spec, options);
  ASSERT_EQ(detected.size(), 1u);
  const EvalObject& part = detected[0];
  EXPECT_EQ(part.name, "obj_000002");
  EXPECT_EQ(part.symmetry_source, "detected");
  EXPECT_EQ(part.num_continuous_symmetries, 1);
  EXPECT_GT(part.symmetries.size(), 300u);  // identity + the sampled continuous rotations
  const Rigid3d gt(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 600));
  const Rigid3d turned(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).toRotationMatrix(), gt.translation);
  const CameraIntrinsics camera(600, 600, 320, 240, 640, 480);
  const PoseErrors with = ComputePoseErrors(turned, gt, part.points, part.diameter_mm, camera, part.symmetries);
  EXPECT_LT(with.mssd_mm, 0.03 * part.diameter_mm);

  options.detect_symmetries = false;
  const std::vector<EvalObject> plain = LoadObjectSet(spec, options);
  EXPECT_EQ(plain[0].symmetry_source, "none");
  ASSERT_EQ(plain[0].symmetries.size(), 1u);
  const PoseErrors without = ComputePoseErrors(turned, gt, plain[0].points, plain[0].diameter_mm, camera);
  EXPECT_GT(without.mssd_mm, 0.3 * part.diameter_mm);
}

// A textured object keeps no detected symmetry: its texture breaks the geometric one (YCB-V 002, a labelled can).
TEST(EvaluationObjects, TexturedObjectsGetNoDetectedSymmetry) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/models/ycbv");
  ObjectSetOptions options;
  options.max_objects = 1;
  const std::vector<EvalObject> objects =
      LoadObjectSet(ParseObjectSetSpec("ycbv", testing::SharedPath("data/models")), options);
  ASSERT_EQ(objects.size(), 1u);
  EXPECT_FALSE(HasOneColour(objects[0].mesh));
  EXPECT_EQ(objects[0].symmetry_source, "none");
  EXPECT_EQ(objects[0].symmetries.size(), 1u);
}

TEST(EvaluationObjects, OneColourMeansNoTextureAndOneColour) {
  TriangleMesh box = MakeBoxMesh(Eigen::Vector3f(10, 10, 10));
  EXPECT_TRUE(HasOneColour(box));
  box.colors[3] = Eigen::Vector3f(0.1f, 0.9f, 0.1f);
  EXPECT_FALSE(HasOneColour(box));
  box.colors.clear();
  EXPECT_TRUE(HasOneColour(box));  // the default material
  box.materials.resize(2);
  box.materials[1].diffuse_color = Eigen::Vector3f(0, 0, 0);
  box.face_materials.assign(box.faces.size(), 0);
  EXPECT_TRUE(HasOneColour(box));
  box.face_materials[0] = 1;
  EXPECT_FALSE(HasOneColour(box));
}

TEST(EvaluateModel, RejectsMissingInputsBeforeAnyWork) {
  ModelEvaluationOptions options;
  options.estimator.weights = "/nonexistent.gpw";
  options.models_root = "/tmp";
  EXPECT_THROW(EvaluateModel(options), gigapose::Error);
  options.estimator.weights = "";
  EXPECT_THROW(options.Check(), gigapose::Error);
}

}  // namespace
}  // namespace gigapose
