// The BOP19 evaluator against the official recall_case fixture and real LM-O data (lmo-mini).
#include "gigapose/eval/bop19_evaluator.h"

#include <cmath>
#include <set>
#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "gigapose/mesh/ply_io.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// testdata/bop_metrics: a byte-for-byte copy of ../shared/fixtures/bop_metrics (testdata/README.md).
std::string FixtureDir() { return testing::TestDataPath("bop_metrics"); }
// The real LM-O image of ../shared/data/lmo-mini (too large for the repository): those tests skip without it.
constexpr const char* kLmo = "data/lmo-mini";
std::string LmoDir() { return testing::SharedPath(kLmo); }

ModelPointsProvider PlyPoints(const BopDataset& dataset) {
  return [&dataset](int obj_id) {
    const TriangleMesh mesh = ReadPly(dataset.ModelPath(obj_id, true), PlyReadOptions{false});
    return VerticesAsMatrix(mesh);
  };
}

BopDataset RecallDataset() {
  BopDatasetOptions options;
  options.split_dir = JoinPaths(FixtureDir(), "recall_case");
  options.models_dir = JoinPaths(FixtureDir(), "models");
  return BopDataset(JoinPaths(FixtureDir(), "recall_case"), options);
}

void CheckAgainstExpected(const MetricScores& scores, const std::string& type, const std::map<int, ModelInfo>& infos) {
  const std::string dir = JoinPaths(FixtureDir(), "recall_case/expected");
  // Errors: one entry per evaluated estimate, raw values (null = +inf).
  const nlohmann::json errors = ReadJsonFile(JoinPaths(dir, "errors_" + type + ".json"));
  ASSERT_EQ(scores.errors.size(), errors.size()) << type;
  std::map<std::tuple<int, int, int, int>, const EstimateErrors*> ours;
  for (const EstimateErrors& e : scores.errors) ours[{e.scene_id, e.im_id, e.obj_id, e.est_id}] = &e;
  for (const nlohmann::json& x : errors) {
    auto it = ours.find({x["scene_id"], x["im_id"], x["obj_id"], x["est_id"]});
    ASSERT_NE(it, ours.end()) << type << " missing " << x.dump();
    EXPECT_EQ(it->second->score, x["score"].get<double>());
    ASSERT_EQ(it->second->errors.size(), x["errors"].size()) << x.dump();
    for (const auto& [gt, v] : x["errors"].items()) {
      const double actual = it->second->errors.at(std::stoi(gt)).at(0);
      if (v[0].is_null()) {
        EXPECT_TRUE(std::isinf(actual)) << type << " " << x.dump();
      } else {
        EXPECT_NEAR(actual, v[0].get<double>(), 1e-9 * std::max(1.0, std::abs(v[0].get<double>()))) << x.dump();
      }
    }
  }
  // Matches per threshold.
  const nlohmann::json matches = ReadJsonFile(JoinPaths(dir, "matches_" + type + ".json"));
  ASSERT_EQ(scores.matches.size(), matches.size());
  for (size_t k = 0; k < matches.size(); ++k) {
    EXPECT_EQ(scores.thresholds[k], matches[k]["threshold"].get<double>());
    EXPECT_EQ(scores.tp_counts[k], matches[k]["tp_count"].get<int>()) << type << " th " << k;
    EXPECT_EQ(scores.targets_count, matches[k]["targets_count"].get<int>());
    std::map<std::tuple<int, int, int>, GtMatch> by_gt;
    for (const GtMatch& m : scores.matches[k]) by_gt[{m.scene_id, m.im_id, m.gt_id}] = m;
    EXPECT_EQ(by_gt.size(), matches[k]["matches"].size()) << type << " th " << k;
    for (const nlohmann::json& x : matches[k]["matches"]) {
      auto it = by_gt.find({x["scene_id"], x["im_id"], x["gt_id"]});
      ASSERT_NE(it, by_gt.end()) << x.dump();
      EXPECT_EQ(it->second.est_id, x["est_id"].get<int>()) << type << " th " << k << " " << x.dump();
      EXPECT_EQ(it->second.valid, x["valid"].get<bool>()) << x.dump();
      EXPECT_EQ(it->second.obj_id, x["obj_id"].get<int>());
      if (x["est_id"].get<int>() >= 0) {
        EXPECT_EQ(it->second.score, x["score"].get<double>());
        EXPECT_NEAR(it->second.error, x["error"][0].get<double>(), 1e-9) << x.dump();
      }
    }
  }
  // Recalls and AR, exactly.
  const nlohmann::json expected = ReadJsonFile(JoinPaths(dir, "scores.json"))["scores"][type];
  ASSERT_EQ(scores.recalls.size(), expected["recalls"].size());
  for (size_t k = 0; k < scores.recalls.size(); ++k) {
    EXPECT_EQ(scores.recalls[k], expected["recalls"][k].get<double>()) << type << " th " << k;
    EXPECT_EQ(scores.thresholds[k], expected["thresholds"][k].get<double>());
    for (const auto& [obj, r] : expected["obj_recalls"][k].items())
      EXPECT_EQ(scores.obj_recalls.at(std::stoi(obj))[k], r.get<double>()) << type << " obj " << obj << " th " << k;
  }
  EXPECT_EQ(scores.targets_count, expected["targets_count"].get<int>());
  EXPECT_EQ(scores.ar, expected["AR"].get<double>()) << type;
}

TEST(Bop19Evaluator, RecallCaseMatchesOfficialScores) {
  const BopDataset dataset = RecallDataset();
  const auto infos = dataset.ModelsInfo(true);
  const auto targets = dataset.ReadTargets(JoinPaths(FixtureDir(), "recall_case/test_targets_bop19.json"));
  const nlohmann::json scores = ReadJsonFile(JoinPaths(FixtureDir(), "recall_case/expected/scores.json"));
  // The results CSV the official scores were computed from, as scores.json names it (relative to recall_case/).
  const BopResults results =
      ReadBopResults(JoinPaths(FixtureDir(), "recall_case/" + scores.at("results_file").get<std::string>()));
  EXPECT_TRUE(results.has_header);
  Bop19Options options;
  options.error_types = {BopErrorType::kMssd, BopErrorType::kMspd};
  options.image_width = scores["im_width"];  // the tless container of the fixture
  options.keep_matches = true;
  const Bop19Report report = EvaluateBop19(dataset, targets, results.estimates, infos, PlyPoints(dataset), nullptr,
                                           options);
  CheckAgainstExpected(report.metrics.at(BopErrorType::kMssd), "mssd", infos);
  CheckAgainstExpected(report.metrics.at(BopErrorType::kMspd), "mspd", infos);
  EXPECT_EQ(report.metrics.at(BopErrorType::kMssd).ar, scores["bop19_average_recall_mssd"].get<double>());
  EXPECT_EQ(report.metrics.at(BopErrorType::kMspd).ar, scores["bop19_average_recall_mspd"].get<double>());
  EXPECT_EQ(report.average_time_per_image, scores["bop19_average_time_per_image"].get<double>());
  // Every row is accounted for: evaluated or ignored with a reason.
  int ignored = 0;
  for (const auto& [reason, count] : report.rows_ignored) ignored += count;
  EXPECT_EQ(report.rows_evaluated + ignored, report.rows_total);
  EXPECT_EQ(report.rows_evaluated, static_cast<int>(report.metrics.at(BopErrorType::kMssd).errors.size()));
  EXPECT_GE(report.rows_ignored.count("ranked below inst_count"), 1u);
  EXPECT_GE(report.rows_ignored.count("object not a target of its image") +
                report.rows_ignored.count("image not a target") + report.rows_ignored.count("image not in the dataset"),
            1u);
}

std::vector<BopEstimate> GtAsEstimates(const BopDataset& dataset, const std::vector<BopTarget>& targets,
                                       const Eigen::Vector3d& shift_fraction, const std::map<int, ModelInfo>& infos) {
  std::vector<BopEstimate> out;
  for (const BopTarget& t : targets) {
    const auto& gts = dataset.ImageGt(t.scene_id, t.im_id);
    for (const BopGtInstance& gt : gts) {
      if (gt.obj_id != t.obj_id) continue;
      BopEstimate e;
      e.scene_id = t.scene_id;
      e.im_id = t.im_id;
      e.obj_id = gt.obj_id;
      e.score = 1.0;
      e.R = gt.R;
      e.t = gt.t + shift_fraction * infos.at(gt.obj_id).diameter;
      e.time = 1.5;
      out.push_back(e);
    }
  }
  return out;
}

TEST(Bop19Evaluator, LmoGroundTruthScoresOne) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  const BopDataset dataset(LmoDir());
  const auto infos = dataset.ModelsInfo(true);
  const auto targets = dataset.ReadTargets("test_targets_bop19_im3_all.json");
  ASSERT_FALSE(targets.empty());
  Bop19Options options;
  options.error_types = {BopErrorType::kMssd, BopErrorType::kMspd};
  const auto estimates = GtAsEstimates(dataset, targets, Eigen::Vector3d::Zero(), infos);
  const Bop19Report report = EvaluateBop19(dataset, targets, estimates, infos, PlyPoints(dataset), nullptr, options);
  EXPECT_EQ(report.metrics.at(BopErrorType::kMssd).ar, 1.0);
  EXPECT_EQ(report.metrics.at(BopErrorType::kMspd).ar, 1.0);
  EXPECT_EQ(report.ar, 1.0);
  EXPECT_EQ(report.metrics.at(BopErrorType::kMssd).targets_count, static_cast<int>(targets.size()));
  EXPECT_EQ(report.average_time_per_image, 1.5);
  EXPECT_EQ(report.rows_evaluated, static_cast<int>(estimates.size()));
}

TEST(Bop19Evaluator, LmoShiftOfTwoTenthsDiameterFollowsThresholds) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  const BopDataset dataset(LmoDir());
  const auto infos = dataset.ModelsInfo(true);
  const auto targets = dataset.ReadTargets("test_targets_bop19_im3_all.json");
  Bop19Options options;
  options.error_types = {BopErrorType::kMssd};
  // A pure translation of 0.2 diameter: every point moves by exactly that much, so MSSD / d = 0.2
  // (up to rounding), correct only for theta > 0.2 (error < theta, strictly).
  const Eigen::Vector3d shift = Eigen::Vector3d(0.6, 0.0, 0.8) * 0.2;
  const auto estimates = GtAsEstimates(dataset, targets, shift, infos);
  const Bop19Report report = EvaluateBop19(dataset, targets, estimates, infos, PlyPoints(dataset), nullptr, options);
  const MetricScores& s = report.metrics.at(BopErrorType::kMssd);
  for (const EstimateErrors& e : s.errors) {
    const double norm = e.errors.begin()->second[0] / infos.at(e.obj_id).diameter;
    EXPECT_NEAR(norm, 0.2, 1e-12) << "obj " << e.obj_id;
  }
  for (size_t k = 0; k < s.thresholds.size(); ++k) {
    double expected_tp = 0;
    for (const EstimateErrors& e : s.errors)
      expected_tp += e.errors.begin()->second[0] / infos.at(e.obj_id).diameter < s.thresholds[k];
    EXPECT_EQ(s.recalls[k], expected_tp / static_cast<double>(s.targets_count)) << "theta " << s.thresholds[k];
    if (s.thresholds[k] < 0.2 - 1e-9) {
      EXPECT_EQ(s.recalls[k], 0.0) << s.thresholds[k];
    }
    if (s.thresholds[k] > 0.2 + 1e-9) {
      EXPECT_EQ(s.recalls[k], 1.0) << s.thresholds[k];
    }
  }
}

TEST(Bop19Evaluator, LmoMegaPoseMatchesReferenceErrors) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  const BopDataset dataset(LmoDir());
  const auto infos = dataset.ModelsInfo(true);
  const auto targets = dataset.ReadTargets("test_targets_bop19_im3_all.json");
  const BopResults results = ReadBopResults(JoinPaths(LmoDir(), "results/cnos-fastsammegapose_lmo-test.csv"));
  Bop19Options options;
  options.error_types = {BopErrorType::kMssd, BopErrorType::kMspd};
  const Bop19Report report =
      EvaluateBop19(dataset, targets, results.estimates, infos, PlyPoints(dataset), nullptr, options);
  // The reference JSON writes +inf as Infinity (not JSON): read it as null.
  std::string text = ReadTextFile(JoinPaths(LmoDir(), "results/reference_errors_cnos-fastsammegapose_im3.json"));
  for (size_t p; (p = text.find("Infinity")) != std::string::npos;) text.replace(p, 8, "null");
  const nlohmann::json ref = nlohmann::json::parse(text);
  std::map<int, const EstimateErrors*> mssd, mspd;
  for (const EstimateErrors& e : report.metrics.at(BopErrorType::kMssd).errors) mssd[e.obj_id] = &e;
  for (const EstimateErrors& e : report.metrics.at(BopErrorType::kMspd).errors) mspd[e.obj_id] = &e;
  ASSERT_EQ(ref["per_target"].size(), targets.size());
  for (const nlohmann::json& t : ref["per_target"]) {
    const int obj = t["obj_id"];
    ASSERT_TRUE(mssd.count(obj)) << obj;
    const double our_mssd = mssd[obj]->errors.begin()->second[0];
    const double our_mspd = mspd[obj]->errors.begin()->second[0];
    if (t["mssd_mm"].is_null()) EXPECT_TRUE(std::isinf(our_mssd)) << obj;
    else EXPECT_NEAR(our_mssd, t["mssd_mm"].get<double>(), 1e-3) << obj;  // reference rounded to 4 decimals
    EXPECT_NEAR(our_mspd, t["mspd_px"].get<double>(), 1e-3) << obj;
  }
  // AR over the 8 targets, as the reference (pixel-centre run) computed it.
  EXPECT_NEAR(report.metrics.at(BopErrorType::kMssd).ar, ref["bop_pixel_centre"]["AR_MSSD"].get<double>(), 1e-12);
  EXPECT_NEAR(report.metrics.at(BopErrorType::kMspd).ar, ref["bop_pixel_centre"]["AR_MSPD"].get<double>(), 1e-12);
}

TEST(Bop19Evaluator, ReportsRowsNamingUnknownObjectsAndImages) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  const BopDataset dataset(LmoDir());
  const auto infos = dataset.ModelsInfo(true);
  const auto targets = dataset.ReadTargets();  // scene 2, image 3, obj 5
  const BopResults results = ParseBopResults(
      "2,3,5,0.9,1 0 0 0 1 0 0 0 1,0 0 1000,1\n2,4,5,1,1 0 0 0 1 0 0 0 1,0 0 1000,2\n"
      "7,3,5,1,1 0 0 0 1 0 0 0 1,0 0 1000,1\n2,3,99,1,1 0 0 0 1 0 0 0 1,0 0 1000,1\n"
      "2,3,1,1,1 0 0 0 1 0 0 0 1,0 0 1000,1\n2,3,5,0.5,1 0 0 0 1 0 0 0 1,0 0 1000,1\n",
      "odd.csv");
  Bop19Options options;
  options.error_types = {BopErrorType::kMssd};
  const Bop19Report r = EvaluateBop19(dataset, targets, results.estimates, infos, PlyPoints(dataset), nullptr, options);
  EXPECT_EQ(r.rows_total, 6);
  EXPECT_EQ(r.rows_evaluated, 1);
  EXPECT_EQ(r.rows_ignored.at("image not in the dataset"), 1);
  EXPECT_EQ(r.rows_ignored.at("scene not in the dataset"), 1);
  EXPECT_EQ(r.rows_ignored.at("object not in the dataset (models_info.json)"), 1);
  EXPECT_EQ(r.rows_ignored.at("object not a target of its image"), 1);
  EXPECT_EQ(r.rows_ignored.at("ranked below inst_count"), 1);
  ASSERT_EQ(r.issues.size(), 5u);
  EXPECT_EQ(r.issues[0].rfind("line 2 ", 0), 0u) << r.issues[0];  // sorted by CSV line
  EXPECT_EQ(r.issues[4].rfind("line 6 ", 0), 0u) << r.issues[4];
  // Time is averaged over every image of the CSV, targets or not: (1 + 2 + 1) / 3.
  EXPECT_DOUBLE_EQ(r.average_time_per_image, 4.0 / 3.0);
}

}  // namespace
}  // namespace gigapose
