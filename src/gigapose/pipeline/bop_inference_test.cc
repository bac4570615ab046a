// RunBopInference on a three-image copy of lmo-mini (image 3 of scene 2 repeated as images 4 and 5), with CNOS-format
// detections made from the GT visible masks and the oracle backend (GT object coordinates rendered at the GT pose).
#include "gigapose/pipeline/bop_inference.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/bop/detections.h"
#include "gigapose/bop/results_csv.h"
#include "gigapose/eval/bop19_evaluator.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/nn/network_architecture.h"
#include "gigapose/nn/random_weights_testing.h"
#include "gigapose/pipeline/bop_evaluation.h"
#include "gigapose/pipeline/oracle_backend.h"
#include "gigapose/render/renderer.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

namespace fs = std::filesystem;

constexpr int kScene = 2;
constexpr int kSourceImage = 3;
const std::vector<int> kImages = {3, 4, 5};
const std::vector<int> kDetectedObjects = {5, 8};
constexpr int kUndetectedObject = 1;  // a target of image 5 without any detection: relabelling

// ../shared/data/lmo-mini (a real LM-O image with its meshes; too large for the repository): every test here
// builds its dataset from it and skips, naming it, when it is absent.
constexpr const char* kLmo = "data/lmo-mini";
std::string LmoMini() { return testing::SharedPath(kLmo); }

// Copies the lmo-mini scene with image 3 repeated as images 4 and 5; writes targets and detections.
struct Fixture {
  std::string root, dataset_dir, detections_path, banks_dir;
  std::vector<BopTarget> targets;
};

nlohmann::json RepeatImage(const nlohmann::json& scene_file) {
  nlohmann::json out;
  for (int im : kImages) out[std::to_string(im)] = scene_file.at(std::to_string(kSourceImage));
  return out;
}

const Fixture& GetFixture() {
  static const Fixture fixture = [] {
    Fixture f;
    f.root = testing::CreateTestDir();
    f.dataset_dir = JoinPaths(f.root, "lmo3");
    const std::string src_scene = JoinPaths(LmoMini(), "test/000002");
    const std::string scene = JoinPaths(f.dataset_dir, "test/000002");
    CreateDirs(JoinPaths(scene, "rgb"));
    fs::copy_file(JoinPaths(LmoMini(), "camera.json"), JoinPaths(f.dataset_dir, "camera.json"));
    fs::create_directory_symlink(JoinPaths(LmoMini(), "models"), JoinPaths(f.dataset_dir, "models"));
    fs::create_directory_symlink(JoinPaths(LmoMini(), "models_eval"), JoinPaths(f.dataset_dir, "models_eval"));
    for (const char* name : {"scene_camera.json", "scene_gt.json", "scene_gt_info.json"}) {
      WriteJsonFile(JoinPaths(scene, name), RepeatImage(ReadJsonFile(JoinPaths(src_scene, name))));
    }
    CreateDirs(JoinPaths(scene, "depth"));
    for (int im : kImages) {
      fs::copy_file(JoinPaths(src_scene, "rgb/000003.png"), JoinPaths(scene, "rgb/" + BopId(im) + ".png"));
      fs::copy_file(JoinPaths(src_scene, "depth/000003.png"), JoinPaths(scene, "depth/" + BopId(im) + ".png"));
    }
    nlohmann::json targets = nlohmann::json::array();
    for (int im : kImages) {
      for (int obj : kDetectedObjects) targets.push_back({{"scene_id", kScene}, {"im_id", im}, {"obj_id", obj}, {"inst_count", 1}});
    }
    targets.push_back({{"scene_id", kScene}, {"im_id", 5}, {"obj_id", kUndetectedObject}, {"inst_count", 1}});
    WriteJsonFile(JoinPaths(f.dataset_dir, "test_targets_bop19.json"), targets);
    f.targets = ReadBopTargets(JoinPaths(f.dataset_dir, "test_targets_bop19.json"));

    // Detections: GT visible masks of the detected objects, plus a lower-scored duplicate of object 5 (inst_count 1
    // keeps one) and one detection with an empty mask (skipped).
    const BopDataset source(LmoMini());
    const std::vector<BopGtInstance>& gt = source.ImageGt(kScene, kSourceImage);
    std::vector<BopDetection> detections;
    for (int im : kImages) {
      for (size_t gt_id = 0; gt_id < gt.size(); ++gt_id) {
        const int obj = gt[gt_id].obj_id;
        if (std::find(kDetectedObjects.begin(), kDetectedObjects.end(), obj) == kDetectedObjects.end()) continue;
        const cv::Mat mask = source.ReadMask(kScene, kSourceImage, static_cast<int>(gt_id), /*visib=*/true);
        const cv::Rect box = cv::boundingRect(mask);
        BopDetection d;
        d.scene_id = kScene;
        d.image_id = im;
        d.category_id = obj;
        d.bbox = Eigen::Vector4d(box.x, box.y, box.width, box.height);
        d.score = 0.9 - 0.01 * obj;
        d.time = 0.25;
        d.has_segmentation = true;
        d.segmentation = EncodeRle(mask);
        detections.push_back(d);
        if (obj == 5) {
          d.score = 0.3;
          detections.push_back(d);
        }
      }
    }
    BopDetection empty = detections.front();
    empty.segmentation = EncodeRle(cv::Mat::zeros(480, 640, CV_8U));
    detections.push_back(empty);
    f.detections_path = JoinPaths(f.root, "detections.json");
    WriteDetections(f.detections_path, detections);
    f.banks_dir = JoinPaths(f.root, "banks");
    return f;
  }();
  return fixture;
}

// The oracle inputs: object coordinates of the target object rendered at its GT pose in the (repeated) image.
struct OracleQuery {
  cv::Mat xyz;
  Rigid3d cam_from_obj;
};

class OracleInputs {
 public:
  std::optional<OracleQuery> Query(int obj_id) {
    auto it = cache_.find(obj_id);
    if (it != cache_.end()) return it->second;
    const BopDataset source(LmoMini());
    std::optional<OracleQuery> query;
    for (const BopGtInstance& gt : source.ImageGt(kScene, kSourceImage)) {
      if (gt.obj_id != obj_id) continue;
      if (!renderer_) renderer_ = Renderer::Create(RendererOptions());
      MeshLoadOptions load;
      load.units = MeshUnits::kMillimetres;
      renderer_->AddMesh(obj_id, LoadMesh(source.ModelPath(obj_id, false), load));
      const Eigen::Matrix3d& K = source.ImageCamera(kScene, kSourceImage).K;
      RenderRequest request;
      request.xyz = true;
      const Rigid3d pose(gt.R, gt.t);
      const RenderResult r = renderer_->Render({RenderInstance{obj_id, pose}}, CameraIntrinsics::FromK(K, 640, 480),
                                               request);
      query = OracleQuery{r.xyz, pose};
    }
    return cache_[obj_id] = query;
  }

 private:
  std::unique_ptr<Renderer> renderer_;
  std::map<int, std::optional<OracleQuery>> cache_;
};

OracleInputs& Oracle() {
  static OracleInputs inputs;
  return inputs;
}

BopInferenceOptions Options(const std::string& out_name) {
  const Fixture& f = GetFixture();
  BopInferenceOptions options;
  options.dataset_dir = f.dataset_dir;
  options.detections_path = f.detections_path;
  options.out_path = JoinPaths(f.root, out_name);
  options.banks_dir = f.banks_dir;
  options.onboarding.render.level = 0;  // 42 views keep the test fast
  options.onboarding.show_progress = false;
  options.show_progress = false;
  return options;
}

// The 42 views of level 0 are ~30 deg apart: a wider viewing-direction kernel than the default (tuned for the 162
// views of level 1) lets the nearest template match.
OracleBackendOptions CoarseViewOracle() {
  OracleBackendOptions options;
  options.view_sigma = 0.5;
  return options;
}

// The oracle backends of one run, given their object's ground truth before each detection (an object the image
// does not show gets an empty coordinate map: no correspondence, as a wrong relabelled detection).
BopInferenceHooks OracleHooks() {
  BopInferenceHooks hooks;
  auto backends = std::make_shared<std::map<int, std::shared_ptr<OracleBackend>>>();
  hooks.backend_for_object = [backends](int obj_id, double diameter_mm) {
    auto backend = std::make_shared<OracleBackend>(diameter_mm, CoarseViewOracle());
    (*backends)[obj_id] = backend;
    return backend;
  };
  hooks.before_estimate = [backends](const InferenceDetection&, int obj_id) {
    const std::optional<OracleQuery> query = Oracle().Query(obj_id);
    backends->at(obj_id)->SetQuery(query ? query->xyz : cv::Mat::zeros(480, 640, CV_32FC3),
                                   query ? query->cam_from_obj : Rigid3d(Eigen::Matrix3d::Identity(),
                                                                         Eigen::Vector3d(0, 0, 1000)));
  };
  return hooks;
}

// The rows without their time (measured, so it differs between runs).
std::string RowsWithoutTime(const std::string& path, bool multi) {
  std::vector<BopEstimate> rows = ReadBopResults(path).estimates;
  for (BopEstimate& e : rows) e.time = 0;
  return FormatBopResults(rows, true, multi);
}

// One complete run, shared by the tests (its banks are cached for the others).
const BopInferenceReport& FullRun() {
  static const BopInferenceReport report = RunBopInference(Options("full.csv"), OracleHooks());
  return report;
}

TEST(BopInference, WritesValidCsvsThatTheEvaluatorScores) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  const BopInferenceReport& report = FullRun();
  EXPECT_EQ(report.images, 3);
  EXPECT_EQ(report.images_processed, 3);
  EXPECT_EQ(report.targets, 7);
  EXPECT_EQ(report.empty_masks, 1);
  EXPECT_EQ(report.detections_read, 9);
  EXPECT_EQ(report.relabelled_targets, 1);
  EXPECT_EQ(report.banks_onboarded, 3);
  // 3 x (2 detections of object 5 + 1 of object 8) + 3 relabelled detections for object 1 in image 5.
  EXPECT_EQ(report.estimates, 12);

  const BopResults results = ReadBopResults(report.csv_path);
  EXPECT_TRUE(results.has_header);
  EXPECT_FALSE(results.has_instance_id);
  EXPECT_EQ(static_cast<int>(results.estimates.size()), report.rows_written);
  // inst_count 1: one row per detected target (object 5 keeps one of its two detections).
  std::map<std::pair<int, int>, int> per_image_obj;
  std::map<int, double> image_time;
  for (const BopEstimate& e : results.estimates) {
    ++per_image_obj[{e.im_id, e.obj_id}];
    EXPECT_GT(e.time, 0.25);  // detection time + estimation time
    if (image_time.count(e.im_id)) {
      EXPECT_EQ(image_time[e.im_id], e.time);
    }
    image_time[e.im_id] = e.time;
  }
  for (int im : kImages) {
    for (int obj : kDetectedObjects) EXPECT_EQ((per_image_obj[{im, obj}]), 1) << "image " << im << " obj " << obj;
  }
  EXPECT_LE((per_image_obj[{5, kUndetectedObject}]), 1);

  const BopResults multi = ReadBopResults(report.multi_csv_path);
  EXPECT_TRUE(multi.has_instance_id);
  EXPECT_EQ(static_cast<int>(multi.estimates.size()), report.hypothesis_rows_written);
  EXPECT_GE(multi.estimates.size(), results.estimates.size() * 2);
  for (const BopEstimate& e : multi.estimates) EXPECT_EQ(e.instance_id, 0);

  // The evaluator scores the CSV (MSSD, MSPD); the oracle on GT masks recovers most poses.
  const BopDataset dataset(GetFixture().dataset_dir);
  std::map<int, Eigen::Matrix3Xd> points;
  ModelPointsProvider provider = [&](int obj_id) {
    if (!points.count(obj_id)) {
      MeshLoadOptions load;
      load.units = MeshUnits::kMillimetres;
      const TriangleMesh mesh = LoadMesh(dataset.ModelPath(obj_id, true), load);
      const Eigen::Matrix3Xd pts = VerticesAsMatrix(mesh);
      points[obj_id] = pts;
    }
    return points[obj_id];
  };
  Bop19Options eval_options;
  eval_options.error_types = {BopErrorType::kMssd, BopErrorType::kMspd};
  const Bop19Report eval = EvaluateBop19(dataset, GetFixture().targets, results.estimates, dataset.ModelsInfo(true),
                                         provider, DepthRenderer(), eval_options);
  GP_LOG(INFO) << "oracle bop-infer: AR " << eval.ar << " (MSSD " << eval.metrics.at(BopErrorType::kMssd).ar
               << ", MSPD " << eval.metrics.at(BopErrorType::kMspd).ar << "), " << report.estimates_unsuccessful
               << " unsuccessful estimates";
  EXPECT_EQ(eval.rows_evaluated, static_cast<int>(results.estimates.size()));
  EXPECT_GT(eval.ar, 0.5) << "oracle localisation on GT masks (6 of the 7 targets are detected)";
  EXPECT_GT(eval.average_time_per_image, 0.25);
}

TEST(BopInference, InterruptedRunsResumeToTheSameRows) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  const BopInferenceReport& full = FullRun();
  BopInferenceOptions options = Options("resumed.csv");
  BopInferenceHooks hooks = OracleHooks();
  hooks.max_new_images = 1;
  BopInferenceReport first = RunBopInference(options, hooks);
  EXPECT_EQ(first.images_processed, 1);
  EXPECT_EQ(first.banks_loaded, 3);  // cached by the full run
  EXPECT_EQ(first.banks_onboarded, 0);
  BopInferenceReport second = RunBopInference(options, hooks);  // image 3 complete, does image 4
  EXPECT_EQ(second.images_skipped, 1);
  EXPECT_EQ(second.images_processed, 1);
  EXPECT_EQ(second.rows_dropped_on_resume, 0);

  // Simulate a crash in the middle of writing the last line.
  std::string text = ReadTextFile(options.out_path);
  ASSERT_GT(text.size(), 20u);
  text.resize(text.size() - 7);
  WriteTextFile(options.out_path, text);
  hooks.max_new_images = -1;
  const BopInferenceReport last = RunBopInference(options, hooks);
  EXPECT_EQ(last.images_skipped, 1);   // image 4's last line was cut: image 4 is redone
  EXPECT_EQ(last.images_processed, 2);
  EXPECT_GE(last.rows_dropped_on_resume, 1);
  // A complete run is not redone.
  const BopInferenceReport again = RunBopInference(options, hooks);
  EXPECT_EQ(again.images_skipped, 3);
  EXPECT_EQ(again.images_processed, 0);

  EXPECT_EQ(RowsWithoutTime(options.out_path, false), RowsWithoutTime(full.csv_path, false));
  EXPECT_EQ(RowsWithoutTime(MultiHypothesisPath(options.out_path), true),
            RowsWithoutTime(full.multi_csv_path, true));
  // No duplicates.
  std::set<std::pair<int, int>> seen;
  for (const BopEstimate& e : ReadBopResults(options.out_path).estimates) {
    EXPECT_TRUE(seen.insert({e.im_id, e.obj_id}).second) << "duplicate row image " << e.im_id << " obj " << e.obj_id;
  }
}

// Three shards (images 3 / 4 / 5 of the targets' order) merged give the unsharded run's rows (all but the measured
// times), for the main, the MultiHypothesis and the hypotheses CSVs; merging twice the same image is an error.
TEST(BopInference, ShardsMergedEqualOneRun) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  const BopInferenceReport& full = FullRun();
  std::vector<std::string> shards;
  int images = 0;
  for (int i = 0; i < 3; ++i) {
    BopInferenceOptions options = Options("shard_" + std::to_string(i) + ".csv");
    options.shard_index = i;
    options.shard_count = 3;
    const BopInferenceReport report = RunBopInference(options, OracleHooks());
    EXPECT_EQ(report.images, 1) << "shard " << i;
    images += report.images_processed;
    shards.push_back(options.out_path);
  }
  EXPECT_EQ(images, 3);
  const std::string merged = JoinPaths(GetFixture().root, "merged.csv");
  MergeBopResults({shards[2], shards[0], shards[1]}, merged);  // any order
  EXPECT_EQ(RowsWithoutTime(merged, false), RowsWithoutTime(full.csv_path, false));
  EXPECT_EQ(RowsWithoutTime(MultiHypothesisPath(merged), true), RowsWithoutTime(full.multi_csv_path, true));
  EXPECT_EQ(ReadTextFile(HypothesesPath(merged)), ReadTextFile(HypothesesPath(full.csv_path)));
  EXPECT_THROW(MergeBopResults({shards[0], shards[0]}, merged), gigapose::Error);
  BopInferenceOptions bad = Options("bad_shard.csv");
  bad.shard_index = 3;
  bad.shard_count = 3;
  EXPECT_THROW(RunBopInference(bad, OracleHooks()), gigapose::Error);
}

// Multi-hypothesis refinement and verification (RGB, then RGB-D with the lmo-mini depth): every kept detection
// writes its verified candidates, best first, with the verification score as its BOP score; the hypotheses CSV
// holds the verification terms; the oracle's refined poses still score like the coarse ones (they start right).
TEST(BopInference, RefinedMultiHypothesisRunsWithAndWithoutDepth) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  const BopInferenceReport& coarse = FullRun();
  for (const bool depth : {false, true}) {
    BopInferenceOptions options = Options(depth ? "refined_rgbd.csv" : "refined_rgb.csv");
    options.refine.iterations = 2;
    options.refine.hypotheses = 3;
    options.use_depth = depth;
    const BopInferenceReport report = RunBopInference(options, OracleHooks());
    EXPECT_EQ(report.images_processed, 3);
    EXPECT_GT(report.refinement_seconds, 0);
    EXPECT_EQ(report.rows_written, coarse.rows_written);
    const BopResults multi = ReadBopResults(report.multi_csv_path);
    EXPECT_LE(multi.estimates.size(), 3u * report.rows_written);
    EXPECT_GE(multi.estimates.size(), static_cast<size_t>(report.rows_written));
    // The main row of each (image, object) is the first, best-scored MultiHypothesis row.
    const BopResults rows = ReadBopResults(report.csv_path);
    for (const BopEstimate& e : rows.estimates) {
      double best = -1;
      for (const BopEstimate& m : multi.estimates) {
        if (m.im_id == e.im_id && m.obj_id == e.obj_id) best = std::max(best, m.score);
      }
      EXPECT_DOUBLE_EQ(e.score, best) << "image " << e.im_id << " obj " << e.obj_id;
      EXPECT_GE(e.score, 0);
      EXPECT_LE(e.score, 1);
    }
    std::istringstream side(ReadTextFile(HypothesesPath(report.csv_path)));
    std::string header, line;
    std::getline(side, header);
    EXPECT_NE(header.find("verification_score"), std::string::npos);
    int lines = 0;
    while (std::getline(side, line)) {
      ++lines;
      const size_t fields = std::count(line.begin(), line.end(), ',') + 1;
      EXPECT_EQ(fields, std::count(header.begin(), header.end(), ',') + 1u) << line;
      EXPECT_EQ(line.find(",,"), std::string::npos) << "verified rows fill every field: " << line;
    }
    EXPECT_EQ(lines, static_cast<int>(multi.estimates.size()));
    BopEvaluationRequest request;
    request.dataset_dir = GetFixture().dataset_dir;
    request.results_path = report.csv_path;
    request.options.error_types = {BopErrorType::kMssd, BopErrorType::kMspd};
    EXPECT_GT(EvaluateBopResultsFile(request)["AR"].get<double>(), 0.5) << (depth ? "RGB-D" : "RGB");
  }
}

TEST(BopInference, CachedBankWithOtherFeaturesIsRemade) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  FullRun();
  BopInferenceOptions options = Options("remade.csv");
  options.banks_dir = JoinPaths(GetFixture().root, "banks_other");
  CreateDirs(options.banks_dir);
  fs::copy_file(JoinPaths(GetFixture().banks_dir, "obj_000005.bank"), JoinPaths(options.banks_dir, "obj_000005.bank"));
  BopInferenceHooks hooks = OracleHooks();
  // A backend with another id.
  class OtherOracle : public OracleBackend {
   public:
    using OracleBackend::OracleBackend;
    std::string Id() const override { return "oracle-other"; }
  };
  hooks.backend_for_object = [](int, double diameter_mm) { return std::make_shared<OtherOracle>(diameter_mm, CoarseViewOracle()); };
  hooks.max_new_images = 0;
  const BopInferenceReport report = RunBopInference(options, hooks);
  EXPECT_EQ(report.banks_remade, 1);
  EXPECT_EQ(report.banks_onboarded, 3);
  EXPECT_EQ(TemplateBank::Load(JoinPaths(options.banks_dir, "obj_000005.bank")).features_id, "oracle-other");
}

// The production path: networks from a weight file (small random-initialised ones: the plumbing, not accuracy).
TEST(BopInference, NetworkPathWithRandomWeights) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  FullRun();
  const std::string dir = testing::CreateTestDir();
  BopInferenceOptions options = Options("network.csv");
  options.weights = testing::WriteTinyRandomWeights(JoinPaths(dir, "tiny.gpw"));
  options.out_path = JoinPaths(dir, "network.csv");
  options.banks_dir = "";  // default: <out>.banks/
  // An oracle bank in the cache is re-made with the networks.
  CreateDirs(options.out_path + ".banks");
  fs::copy_file(JoinPaths(GetFixture().banks_dir, "obj_000005.bank"),
                JoinPaths(options.out_path + ".banks", "obj_000005.bank"));
  const BopInferenceReport report = RunBopInference(options);
  GP_LOG(INFO) << "network bop-infer (vit_tiny random, level 0): onboarding " << report.onboarding_seconds
               << " s for 3 objects, estimation " << report.estimation_seconds << " s for " << report.estimates
               << " detections, total " << report.total_seconds << " s";
  EXPECT_EQ(report.banks_remade, 1);
  EXPECT_EQ(report.banks_onboarded, 3);
  EXPECT_EQ(report.images_processed, 3);
  EXPECT_EQ(report.estimates, 12);
  const BopResults results = ReadBopResults(report.csv_path);
  EXPECT_EQ(static_cast<int>(results.estimates.size()), report.rows_written);
  EXPECT_EQ(static_cast<int>(ReadBopResults(report.multi_csv_path).estimates.size()), report.hypothesis_rows_written);
  EXPECT_NE(TemplateBank::Load(JoinPaths(options.out_path + ".banks", "obj_000005.bank")).features_id, "oracle");

  // Banks of the same networks without the in-plane smoothing are re-made when it is asked for.
  options.onboarding.inplane_smoothing_deg = 22.5;
  options.out_path = JoinPaths(dir, "smoothed.csv");
  options.banks_dir = JoinPaths(dir, "network.csv.banks");
  const BopInferenceReport smoothed = RunBopInference(options);
  EXPECT_EQ(smoothed.banks_remade, 3);
  EXPECT_DOUBLE_EQ(TemplateBank::Load(JoinPaths(options.banks_dir, "obj_000005.bank")).inplane_smoothing_deg, 22.5);
}

std::string ErrorOf(const BopInferenceOptions& options) {
  try {
    RunBopInference(options, OracleHooks());
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(BopInference, BadInputGivesClearErrors) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  BopInferenceOptions options = Options("bad.csv");
  options.detections_path = JoinPaths(GetFixture().root, "no_such_detections.json");
  std::string error = ErrorOf(options);
  EXPECT_NE(error.find("no_such_detections.json"), std::string::npos) << error;

  // A detection naming an object without a model.
  std::vector<BopDetection> detections = ReadDetections(GetFixture().detections_path).detections;
  detections.front().category_id = 99;
  options.detections_path = JoinPaths(GetFixture().root, "detections_obj99.json");
  WriteDetections(options.detections_path, detections);
  error = ErrorOf(options);
  EXPECT_NE(error.find("object 99"), std::string::npos) << error;
  EXPECT_NE(error.find("obj_000099.ply"), std::string::npos) << error;

  // A target naming an object without a model.
  options.detections_path = GetFixture().detections_path;
  const std::string targets = JoinPaths(GetFixture().root, "targets_obj42.json");
  WriteJsonFile(targets, nlohmann::json::array({{{"scene_id", 2}, {"im_id", 3}, {"obj_id", 42}, {"inst_count", 1}}}));
  options.targets_path = targets;
  error = ErrorOf(options);
  EXPECT_NE(error.find("obj_000042.ply"), std::string::npos) << error;

  // A file that is not a results CSV where the output should go is not overwritten silently.
  options.targets_path = "";
  options.out_path = JoinPaths(GetFixture().root, "not_results.csv");
  WriteTextFile(options.out_path, "hello,world\n");
  error = ErrorOf(options);
  EXPECT_NE(error.find("not_results.csv"), std::string::npos) << error;

  // Missing dataset.
  options = Options("bad2.csv");
  options.dataset_dir = JoinPaths(GetFixture().root, "no_dataset");
  EXPECT_FALSE(ErrorOf(options).empty());
}

TEST(BopInference, MultiHypothesisPath) {
  GIGAPOSE_SKIP_WITHOUT_SHARED(kLmo);
  EXPECT_EQ(MultiHypothesisPath("a/b.csv"), "a/b_MultiHypothesis.csv");
  EXPECT_EQ(MultiHypothesisPath("a/b"), "a/b_MultiHypothesis.csv");
}

}  // namespace
}  // namespace gigapose
