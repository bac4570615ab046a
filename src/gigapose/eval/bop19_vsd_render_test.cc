// VSD through the project's OpenGL renderer on real LM-O data (lmo-mini): GT written as results
// scores AR_VSD = 1, and the MegaPose submission matches the reference per-target VSD errors (the
// reference used a numpy z-buffer instead of the BOP vispy renderer, so a small tolerance).
#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <set>
#include <utility>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "gigapose/eval/bop19_evaluator.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/render/depth_render_function.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// The real LM-O image of ../shared/data/lmo-mini (too large for the repository): these tests skip without it.
constexpr const char* kLmo = "data/lmo-mini";
std::string LmoDir() { return testing::SharedPath(kLmo); }

struct RenderSetup {
  explicit RenderSetup(const BopDataset& dataset) : dataset_(dataset) {}
  const TriangleMesh& Mesh(int obj_id) {
    auto it = meshes_.find(obj_id);
    if (it != meshes_.end()) return it->second;
    MeshLoadOptions o;
    o.units = MeshUnits::kMillimetres;
    return meshes_[obj_id] = LoadMesh(dataset_.ModelPath(obj_id, true), o);
  }
  ModelPointsProvider Points() {
    return [this](int obj_id) {
      const TriangleMesh& mesh = Mesh(obj_id);
      return VerticesAsMatrix(mesh);
    };
  }
  DepthRenderer Depth() {
    return MakeDepthRenderFunction([this](int obj_id) -> const TriangleMesh& { return Mesh(obj_id); });
  }
  const BopDataset& dataset_;
  std::map<int, TriangleMesh> meshes_;
};

TEST(Bop19VsdRender, GroundTruthScoresOne) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  const BopDataset dataset(LmoDir());
  const auto infos = dataset.ModelsInfo(true);
  const auto targets = dataset.ReadTargets("test_targets_bop19_im3_all.json");
  ASSERT_FALSE(targets.empty());
  // Every GT instance of every target image, as an estimate.
  std::set<std::pair<int, int>> images;
  for (const BopTarget& t : targets) images.insert({t.scene_id, t.im_id});
  std::vector<BopEstimate> estimates;
  for (const auto& [scene_id, im_id] : images) {
    for (const BopGtInstance& gt : dataset.ImageGt(scene_id, im_id)) {
      BopEstimate e;
      e.scene_id = scene_id;
      e.im_id = im_id;
      e.obj_id = gt.obj_id;
      e.R = gt.R;
      e.t = gt.t;
      e.time = 0.5;
      estimates.push_back(e);
    }
  }
  RenderSetup setup(dataset);
  const Bop19Report report = EvaluateBop19(dataset, targets, estimates, infos, setup.Points(), setup.Depth());
  EXPECT_EQ(report.metrics.at(BopErrorType::kVsd).ar, 1.0);
  EXPECT_EQ(report.metrics.at(BopErrorType::kMssd).ar, 1.0);
  EXPECT_EQ(report.metrics.at(BopErrorType::kMspd).ar, 1.0);
  EXPECT_EQ(report.ar, 1.0);
  EXPECT_EQ(report.metrics.at(BopErrorType::kVsd).recalls.size(), 100u);
}

TEST(Bop19VsdRender, MegaPoseMatchesReferenceVsd) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  const BopDataset dataset(LmoDir());
  const auto infos = dataset.ModelsInfo(true);
  const auto targets = dataset.ReadTargets("test_targets_bop19_im3_all.json");
  const BopResults results = ReadBopResults(JoinPaths(LmoDir(), "results/cnos-fastsammegapose_lmo-test.csv"));
  RenderSetup setup(dataset);
  Bop19Options options;
  options.error_types = {BopErrorType::kVsd};
  const Bop19Report report =
      EvaluateBop19(dataset, targets, results.estimates, infos, setup.Points(), setup.Depth(), options);
  std::string text = ReadTextFile(JoinPaths(LmoDir(), "results/reference_errors_cnos-fastsammegapose_im3.json"));
  for (size_t p; (p = text.find("Infinity")) != std::string::npos;) text.replace(p, 8, "null");
  const nlohmann::json ref = nlohmann::json::parse(text);
  std::map<int, const EstimateErrors*> vsd;
  for (const EstimateErrors& e : report.metrics.at(BopErrorType::kVsd).errors) vsd[e.obj_id] = &e;
  double max_diff = 0;
  ASSERT_EQ(ref["per_target"].size(), targets.size());
  for (const nlohmann::json& t : ref["per_target"]) {
    const int obj = t["obj_id"];
    ASSERT_TRUE(vsd.count(obj));
    const std::vector<double>& ours = vsd[obj]->errors.begin()->second;
    ASSERT_EQ(ours.size(), t["vsd"].size()) << "obj " << obj;
    for (size_t k = 0; k < ours.size(); ++k) {
      EXPECT_NEAR(ours[k], t["vsd"][k].get<double>(), 0.01) << "obj " << obj << " tau " << k;
      max_diff = std::max(max_diff, std::abs(ours[k] - t["vsd"][k].get<double>()));
    }
  }
  std::cout << "max |VSD - reference| over " << ref["per_target"].size() << " targets x every tau: " << max_diff
            << "\n";
  EXPECT_NEAR(report.metrics.at(BopErrorType::kVsd).ar, ref["bop_pixel_centre"]["AR_VSD"].get<double>(), 0.01);
}

}  // namespace
}  // namespace gigapose
