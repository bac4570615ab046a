// Parity with the bop_toolkit fixtures of testdata/bop_metrics/ (README "Suggested tolerances").
#include "gigapose/eval/pose_error.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/mesh/ply_io.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// testdata/bop_metrics: a byte-for-byte copy of ../shared/fixtures/bop_metrics (testdata/README.md).
std::string FixtureDir() { return testing::TestDataPath("bop_metrics"); }

Eigen::Matrix3d M3(const nlohmann::json& v) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = v[i].get<double>();
  return m;
}
Eigen::Vector3d V3(const nlohmann::json& v) { return {v[0].get<double>(), v[1].get<double>(), v[2].get<double>()}; }

Eigen::Matrix3Xd Points(int obj_id) {
  const TriangleMesh mesh = ReadPly(JoinPaths(FixtureDir(), "models/obj_" + BopId(obj_id) + ".ply"));
  return VerticesAsMatrix(mesh);
}

void ExpectRel(double actual, double expected, double rel, const std::string& what) {
  EXPECT_LE(std::abs(actual - expected), rel * std::max(1.0, std::abs(expected))) << what << ": " << actual << " vs "
                                                                                  << expected;
}

TEST(BopArange, MatchesNumpy) {
  const nlohmann::json json = ReadJsonFile(JoinPaths(FixtureDir(), "pose_errors.json"));
  const std::vector<double> mssd = BopArange(0.05, 0.51, 0.05);
  const std::vector<double> mspd = BopArange(5, 51, 5);
  ASSERT_EQ(mssd.size(), json["mssd_thresholds"].size());
  for (size_t i = 0; i < mssd.size(); ++i) EXPECT_EQ(mssd[i], json["mssd_thresholds"][i].get<double>()) << i;
  ASSERT_EQ(mspd.size(), json["mspd_thresholds"].size());
  for (size_t i = 0; i < mspd.size(); ++i) EXPECT_EQ(mspd[i], json["mspd_thresholds"][i].get<double>()) << i;
}

TEST(Symmetries, MatchFixture) {
  const auto infos = ReadModelsInfo(JoinPaths(FixtureDir(), "models/models_info.json"));
  const nlohmann::json json = ReadJsonFile(JoinPaths(FixtureDir(), "symmetries.json"));
  for (const auto& [key, entry] : json.items()) {
    const int obj_id = std::stoi(key);
    const auto syms = GetSymmetryTransformations(infos.at(obj_id), 0.01);
    const nlohmann::json& list = entry.contains("transforms") ? entry["transforms"] : entry["symmetries"];
    ASSERT_EQ(static_cast<int>(syms.size()), entry["count"].get<int>()) << "obj " << obj_id;
    ASSERT_EQ(syms.size(), list.size());
    for (size_t i = 0; i < syms.size(); ++i) {
      EXPECT_LE((syms[i].R - M3(list[i]["R"])).cwiseAbs().maxCoeff(), 1e-12) << "obj " << obj_id << " sym " << i;
      EXPECT_LE((syms[i].t - V3(list[i]["t"])).cwiseAbs().maxCoeff(), 1e-12) << "obj " << obj_id << " sym " << i;
    }
  }
}

TEST(PoseErrors, MatchFixtureEveryCase) {
  const auto infos = ReadModelsInfo(JoinPaths(FixtureDir(), "models/models_info.json"));
  const nlohmann::json json = ReadJsonFile(JoinPaths(FixtureDir(), "pose_errors.json"));
  // The thresholds the fixture lists (equal to BopArange's: BopArange.MatchesNumpy).
  const std::vector<double> mssd_th = json["mssd_thresholds"].get<std::vector<double>>();
  const std::vector<double> mspd_th = json["mspd_thresholds"].get<std::vector<double>>();
  std::map<int, Eigen::Matrix3Xd> pts;
  std::map<int, std::vector<SymmetryTransform>> syms;
  for (const auto& [obj, info] : infos) {
    pts[obj] = Points(obj);
    syms[obj] = GetSymmetryTransformations(info, json["max_sym_disc_step"].get<double>());
  }
  const std::vector<SymmetryTransform> identity(1);
  int cases = 0;
  for (const nlohmann::json& c : json["cases"]) {
    const std::string id = c["id"];
    const int obj = c["obj_id"];
    const Eigen::Matrix3d Re = M3(c["R_est"]), Rg = M3(c["R_gt"]), K = M3(c["K"]);
    const Eigen::Vector3d te = V3(c["t_est"]), tg = V3(c["t_gt"]);
    const double diameter = c["diameter"];
    const int width = c["width"];
    const nlohmann::json& x = c["expected"];
    ASSERT_TRUE(pts.count(obj)) << id << ": object " << obj << " is not in models_info.json";
    EXPECT_EQ(static_cast<int>(syms[obj].size()), x["n_syms"].get<int>()) << id;
    const double mssd = Mssd(Re, te, Rg, tg, pts[obj], syms[obj]);
    const double mspd = Mspd(Re, te, Rg, tg, K, pts[obj], syms[obj]);
    ExpectRel(mssd, x["mssd"], 1e-9, id + " mssd");
    ExpectRel(mspd, x["mspd"], 1e-9, id + " mspd");
    ExpectRel(Mssd(Re, te, Rg, tg, pts[obj], identity), x["mssd_no_sym"], 1e-9, id + " mssd_no_sym");
    ExpectRel(Mspd(Re, te, Rg, tg, K, pts[obj], identity), x["mspd_no_sym"], 1e-9, id + " mspd_no_sym");
    ExpectRel(Add(Re, te, Rg, tg, pts[obj]), x["add"], 1e-9, id + " add");
    ExpectRel(Adi(Re, te, Rg, tg, pts[obj]), x["adi"], 1e-9, id + " adi");
    ExpectRel(TranslationError(te, tg), x["te"], 1e-9, id + " te");
    ExpectRel(ProjectionError(Re, te, Rg, tg, K, pts[obj]), x["proj"], 1e-9, id + " proj");
    EXPECT_NEAR(RotationErrorDeg(Re, Rg), x["re_deg"].get<double>(), 1e-5) << id;
    const bool overlap = SpheresOverlap(te, tg, diameter);
    EXPECT_EQ(overlap, x["spheres_overlap"].get<bool>()) << id;
    const double pipeline = overlap ? mssd : std::numeric_limits<double>::infinity();
    if (x["mssd_pipeline"].is_null()) {
      EXPECT_TRUE(std::isinf(pipeline)) << id;
    } else {
      ExpectRel(pipeline, x["mssd_pipeline"], 1e-9, id + " mssd_pipeline");
      ExpectRel(pipeline / diameter, x["mssd_over_diameter"], 1e-9, id + " mssd_over_diameter");
    }
    const double mspd_scaled = (640.0 / width) * mspd;
    ExpectRel(mspd_scaled, x["mspd_times_640_over_width"], 1e-9, id + " mspd scaled");
    ASSERT_EQ(x["mssd_correct"].size(), mssd_th.size()) << id;
    ASSERT_EQ(x["mspd_correct"].size(), mspd_th.size()) << id;
    for (size_t k = 0; k < mssd_th.size(); ++k) {
      EXPECT_EQ(pipeline / diameter < mssd_th[k], x["mssd_correct"][k].get<bool>()) << id << " th " << k;
    }
    for (size_t k = 0; k < mspd_th.size(); ++k) {
      EXPECT_EQ(mspd_scaled < mspd_th[k], x["mspd_correct"][k].get<bool>()) << id << " th " << k;
    }
    ++cases;
  }
  EXPECT_EQ(cases, static_cast<int>(json["cases"].size()));
  EXPECT_GT(cases, 0);
}

cv::Mat DecodeFixtureDepth(const std::string& name) {
  // depth_mm = float32(u16) * float32(0.1), as the fixture README states.
  return ReadDepthImageMm(JoinPaths(FixtureDir(), "vsd/" + name), 0.1);
}

TEST(Vsd, MatchesFixtureEveryCase) {
  const nlohmann::json json = ReadJsonFile(JoinPaths(FixtureDir(), "vsd/vsd_cases.json"));
  const Eigen::Matrix3d K = M3(json["K"]);
  VsdOptions options;
  options.delta = json["delta"];
  ASSERT_EQ(options.taus.size(), json["taus"].size());
  for (size_t i = 0; i < options.taus.size(); ++i) EXPECT_EQ(options.taus[i], json["taus"][i].get<double>());
  int cases = 0;
  for (const nlohmann::json& c : json["cases"]) {
    const std::string id = c["id"];
    const int obj = c["obj_id"];
    const double diameter = json["diameters"][std::to_string(obj)];
    const cv::Mat test = DecodeFixtureDepth(c["depth_test_png"]);
    const cv::Mat est = DecodeFixtureDepth(c["depth_est_png"]);
    const cv::Mat gt = DecodeFixtureDepth(c["depth_gt_png"]);
    ASSERT_EQ(test.cols, json["image_width"].get<int>());
    const nlohmann::json& x = c["expected"];
    const VsdReport r = Vsd(test, est, gt, K, diameter, options);
    EXPECT_EQ(r.count_valid_test, x["count_valid_test"].get<int>()) << id;
    EXPECT_EQ(r.count_render_gt, x["count_render_gt"].get<int>()) << id;
    EXPECT_EQ(r.count_render_est, x["count_render_est"].get<int>()) << id;
    EXPECT_EQ(r.count_visib_gt, x["count_visib_gt"].get<int>()) << id;
    EXPECT_EQ(r.count_visib_est, x["count_visib_est"].get<int>()) << id;
    EXPECT_EQ(r.count_inter, x["count_inter"].get<int>()) << id;
    EXPECT_EQ(r.count_union, x["count_union"].get<int>()) << id;
    VsdOptions tlinear = options;
    tlinear.cost = VsdCost::kTlinear;
    const VsdReport rt = Vsd(test, est, gt, K, diameter, tlinear);
    const bool overlap = OverlappingSphereProjections(0.5 * diameter, V3(c["t_est"]), V3(c["t_gt"]));
    EXPECT_EQ(overlap, x["sphere_projections_overlap"].get<bool>()) << id;
    ASSERT_EQ(r.errors.size(), options.taus.size()) << id;
    for (size_t k = 0; k < options.taus.size(); ++k) {
      EXPECT_EQ(r.count_dist_ge_tau[k], x["count_dist_ge_tau"][k].get<int>()) << id << " tau " << k;
      EXPECT_NEAR(r.errors[k], x["vsd_step"][k].get<double>(), 1e-12) << id << " tau " << k;
      EXPECT_NEAR(rt.errors[k], x["vsd_tlinear"][k].get<double>(), 1e-12) << id << " tau " << k;
      EXPECT_NEAR(overlap ? r.errors[k] : 1.0, x["vsd_pipeline"][k].get<double>(), 1e-12) << id << " tau " << k;
    }
    ++cases;
  }
  EXPECT_EQ(cases, static_cast<int>(json["cases"].size()));
  EXPECT_GT(cases, 0);
}

TEST(Vsd, RejectsSizeMismatch) {
  const cv::Mat a = cv::Mat::zeros(4, 4, CV_32F), b = cv::Mat::zeros(4, 5, CV_32F);
  EXPECT_THROW(Vsd(a, b, a, Eigen::Matrix3d::Identity(), 10.0), Error);
}

}  // namespace
}  // namespace gigapose
