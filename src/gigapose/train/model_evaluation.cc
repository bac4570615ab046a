#include "gigapose/train/model_evaluation.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/eval/pose_error.h"
#include "gigapose/geometry/template_poses.h"
#include "gigapose/geometry/rotation.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/nn/network_architecture.h"
#include "gigapose/nn/weight_file.h"
#include "gigapose/pipeline/line_plot.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/train/keypoint_sampler.h"
#include "gigapose/train/training_data.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/progress_bar.h"
#include "gigapose/util/statistics.h"

namespace gigapose {
namespace fs = std::filesystem;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kViewThresholdDeg = 20.0;

double WrappedAngleDeg(double a, double b) {
  double d = std::fmod(std::abs(a - b), 2 * M_PI);
  if (d > M_PI) d = 2 * M_PI - d;
  return d * 180.0 / M_PI;
}

struct EvalObject {
  std::string set, name;
  TriangleMesh mesh;          // mm
  double diameter_mm = 0;
  Eigen::Matrix3Xd points;    // vertices (mm), for MSSD / MSPD
};

std::vector<EvalObject> LoadObjectSet(const std::string& set, const ModelEvaluationOptions& options) {
  const std::string dir = JoinPaths(options.models_root, set);
  GP_CHECK(DirExists(dir)) << "evaluation models directory '" << dir << "' does not exist";
  const std::string info_path = JoinPaths(dir, "models_info.json");
  const std::map<int, ModelInfo> infos = FileExists(info_path) ? ReadModelsInfo(info_path) : std::map<int, ModelInfo>();
  std::vector<EvalObject> objects;
  if (set == "ycbv") {
    // models_info.json is keyed by BOP obj_id in the folder order (README of ../shared/data).
    std::vector<std::string> names;
    for (const auto& item : fs::directory_iterator(dir)) {
      if (FileExists(JoinPaths(item.path().string(), "textured.obj"))) names.push_back(item.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    for (size_t i = 0; i < names.size(); ++i) {
      EvalObject object;
      object.set = set;
      object.name = names[i];
      MeshLoadOptions load;
      load.units = MeshUnits::kMetres;  // google_16k OBJ files are in metres
      object.mesh = LoadMesh(JoinPaths(JoinPaths(dir, names[i]), "textured.obj"), load);
      const auto info = infos.find(static_cast<int>(i) + 1);
      object.diameter_mm = info != infos.end() ? info->second.diameter : 0;
      objects.push_back(std::move(object));
    }
  } else if (set == "tless") {
    std::vector<std::string> files;
    for (const auto& item : fs::directory_iterator(dir)) {
      if (item.path().extension() == ".stl") files.push_back(item.path().filename().string());
    }
    std::sort(files.begin(), files.end());
    for (const std::string& file : files) {
      EvalObject object;
      object.set = set;
      object.name = fs::path(file).stem().string();
      MeshLoadOptions load;
      load.units = MeshUnits::kMillimetres;
      object.mesh = LoadMesh(JoinPaths(dir, file), load);
      const int obj_id = std::stoi(object.name.substr(object.name.find('_') + 1));
      const auto info = infos.find(obj_id);
      object.diameter_mm = info != infos.end() ? info->second.diameter : 0;
      objects.push_back(std::move(object));
    }
  } else {
    GP_THROW() << "unknown object set '" << set << "' (known: ycbv, tless)";
  }
  GP_CHECK(!objects.empty()) << "no model found in '" << dir << "'";
  if (options.max_objects_per_set > 0 && static_cast<int>(objects.size()) > options.max_objects_per_set) {
    objects.resize(options.max_objects_per_set);
  }
  for (EvalObject& object : objects) {
    // Centre on the bounding box (as BOP model frames are; T-LESS already is), keep the size.
    NormalizeMesh(&object.mesh, (object.mesh.MaxCorner() - object.mesh.MinCorner()).norm());
    if (object.mesh.colors.empty() && object.mesh.materials.empty()) {
      object.mesh.colors.assign(object.mesh.vertices.size(), Eigen::Vector3f(0.6f, 0.6f, 0.6f));  // grey CAD
    }
    object.points = VerticesAsMatrix(object.mesh);
    if (object.diameter_mm <= 0) object.diameter_mm = MeshDiameter(object.mesh.vertices);
  }
  return objects;
}

// Errors of one estimate against GT.
struct QueryResult {
  std::string set, object, condition;
  int query = 0;
  double iou = 1;
  std::string degradation = "none";
  bool success = false;
  double top1_view_err = kInf, best5_view_err = kInf, final_view_err = kInf;
  double inplane_err = std::numeric_limits<double>::quiet_NaN(), scale_err = std::numeric_limits<double>::quiet_NaN();
  double mssd_rel = kInf, mspd_px = kInf;
  double visible_fraction = 1;
  EstimateTimings timings;
};

QueryResult Score(const EstimateReport& report, const TemplateBank& bank, const EvalObject& object,
                  const QueryScene& scene) {
  QueryResult r;
  r.success = report.success && !report.hypotheses.empty();
  r.timings = report.timings;
  const Eigen::Matrix3d& R_gt = scene.cam_from_obj.rotation;
  for (const PoseHypothesis& h : report.hypotheses) {
    if (h.template_id < 0) continue;
    const double err = ViewingAngleDeg(bank.poses[h.template_id].rotation, R_gt);
    r.best5_view_err = std::min(r.best5_view_err, err);
    if (h.retrieval_rank == 0) r.top1_view_err = err;
  }
  if (!r.success) return r;
  const PoseHypothesis& top = report.hypotheses[0];
  r.final_view_err = ViewingAngleDeg(bank.poses[top.template_id].rotation, R_gt);
  if (r.final_view_err < kViewThresholdDeg) {
    CropView query, templ;
    query.crop_from_image = report.query_crop_from_image;
    query.camera = scene.camera;
    query.cam_from_obj = scene.cam_from_obj;
    templ.crop_from_image = bank.crop_from_image[top.template_id];
    templ.camera = bank.template_camera;
    templ.cam_from_obj = bank.poses[top.template_id];
    const Eigen::Matrix3d& M = top.query_crop_from_template_crop;
    const double s_pred = std::sqrt(std::abs(M.topLeftCorner<2, 2>().determinant()));
    r.scale_err = std::abs(s_pred / RelativeScale(query, templ) - 1.0);
    // Predicted in-plane angle: the final rotation is Rz(theta) R_T, so theta = zxy angle of R R_T^T, as the GT.
    CropView predicted = query;
    predicted.cam_from_obj.rotation = top.cam_from_obj.rotation;
    r.inplane_err = WrappedAngleDeg(RelativeInplane(predicted, templ), RelativeInplane(query, templ));
  }
  const PoseErrors errors =
      ComputePoseErrors(top.cam_from_obj, scene.cam_from_obj, object.points, object.diameter_mm, scene.camera);
  r.mssd_rel = errors.mssd_rel;
  r.mspd_px = errors.mspd_px * (640.0 / scene.camera.width);  // BOP19 scales MSPD to a 640-px-wide image
  return r;
}

ConditionMetrics Aggregate(const std::string& condition, double target_iou, const std::vector<QueryResult>& rows) {
  ConditionMetrics m;
  m.condition = condition;
  m.target_iou = target_iou;
  m.num_queries = static_cast<int>(rows.size());
  const std::vector<double> mssd_th = BopArange(0.05, 0.51, 0.05), mspd_th = BopArange(5, 51, 5);
  m.mssd_recall.assign(mssd_th.size(), 0);
  m.mspd_recall.assign(mspd_th.size(), 0);
  std::vector<double> view, inplane, scale, mssd, mspd;
  double iou_sum = 0;
  for (const QueryResult& r : rows) {
    iou_sum += r.iou;
    m.num_success += r.success;
    m.top1_accuracy += r.top1_view_err < kViewThresholdDeg;
    m.top5_accuracy += r.best5_view_err < kViewThresholdDeg;
    view.push_back(r.top1_view_err);
    if (std::isfinite(r.inplane_err)) inplane.push_back(r.inplane_err);
    if (std::isfinite(r.scale_err)) scale.push_back(r.scale_err);
    mssd.push_back(r.mssd_rel);
    mspd.push_back(r.mspd_px);
    for (size_t k = 0; k < mssd_th.size(); ++k) m.mssd_recall[k] += r.mssd_rel < mssd_th[k];
    for (size_t k = 0; k < mspd_th.size(); ++k) m.mspd_recall[k] += r.mspd_px < mspd_th[k];
  }
  const double n = std::max<size_t>(1, rows.size());
  m.mean_iou = iou_sum / n;
  m.top1_accuracy /= n;
  m.top5_accuracy /= n;
  for (double& x : m.mssd_recall) x /= n;
  for (double& x : m.mspd_recall) x /= n;
  for (double x : m.mssd_recall) m.ar_mssd += x / m.mssd_recall.size();
  for (double x : m.mspd_recall) m.ar_mspd += x / m.mspd_recall.size();
  m.median_viewpoint_error_deg = Median(view);
  m.median_inplane_error_deg = Median(inplane);
  m.median_scale_error = Median(scale);
  m.median_mssd_rel = Median(mssd);
  m.median_mspd_px = Median(mspd);
  return m;
}

RealImageResult EvaluateExample(PoseEstimator& estimator, const std::string& dir) {
  const ExampleImage example = LoadExampleImage(dir);
  RealImageResult result;
  result.name = example.name;
  const TemplateBank bank = estimator.Onboard(example.mesh, example.mesh_path);
  Detection detection;
  detection.mask = example.mask;
  const EstimateReport report = estimator.Estimate(example.rgb, detection, example.camera, bank);
  result.success = report.success;
  if (!report.success) return result;
  const PoseHypothesis& top = report.hypotheses[0];
  const PoseErrors errors = ComputePoseErrors(top.cam_from_obj, example.cam_from_obj, VerticesAsMatrix(example.mesh),
                                              example.diameter_mm, example.camera);
  result.mssd_mm = errors.mssd_mm;
  result.mssd_rel = errors.mssd_rel;
  result.mspd_px = errors.mspd_px;
  result.rotation_error_deg = errors.rotation_error_deg;
  result.translation_error_mm = errors.translation_error_mm;
  result.score = top.score;
  const Eigen::Matrix3d& R = top.cam_from_obj.rotation;
  const Eigen::Vector3d& t = top.cam_from_obj.translation;
  result.pose = {{"R", {R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2)}},
                 {"t_mm", {t.x(), t.y(), t.z()}}};
  return result;
}

nlohmann::json ConditionJson(const ConditionMetrics& m) {
  return {{"condition", m.condition},
          {"target_iou", m.target_iou},
          {"mean_iou", m.mean_iou},
          {"num_queries", m.num_queries},
          {"num_success", m.num_success},
          {"top1_accuracy_20deg", m.top1_accuracy},
          {"top5_accuracy_20deg", m.top5_accuracy},
          {"median_viewpoint_error_deg", m.median_viewpoint_error_deg},
          {"median_inplane_error_deg", m.median_inplane_error_deg},
          {"median_scale_error", m.median_scale_error},
          {"mssd_recall", m.mssd_recall},
          {"mspd_recall", m.mspd_recall},
          {"ar_mssd", m.ar_mssd},
          {"ar_mspd", m.ar_mspd},
          {"median_mssd_rel", m.median_mssd_rel},
          {"median_mspd_px", m.median_mspd_px}};
}

std::string Fixed(double v, int digits) {
  if (!std::isfinite(v)) return "-";
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

void WriteIouPlot(const ModelEvaluationReport& report, const std::string& path) {
  std::vector<PlotSeries> accuracy, ar;
  for (const auto& [set, conditions] : report.sets) {
    PlotSeries top1{set + " top-1 retrieval < 20 deg", {}, {}, true}, ar_mssd{set + " AR_MSSD", {}, {}, true},
        ar_mspd{set + " AR_MSPD", {}, {}, true};
    for (const ConditionMetrics& m : conditions) {
      top1.x.push_back(m.mean_iou);
      top1.y.push_back(100 * m.top1_accuracy);
      ar_mssd.x.push_back(m.mean_iou);
      ar_mssd.y.push_back(m.ar_mssd);
      ar_mspd.x.push_back(m.mean_iou);
      ar_mspd.y.push_back(m.ar_mspd);
    }
    accuracy.push_back(top1);
    ar.push_back(ar_mssd);
    ar.push_back(ar_mspd);
  }
  LinePlotOptions a;
  a.title = "retrieval accuracy vs mask IoU";
  a.x_label = "mask IoU with the GT visible mask";
  a.y_label = "top-1 accuracy (%)";
  a.y_min = 0;
  a.y_max = 100;
  LinePlotOptions b = a;
  b.title = "pose recall vs mask IoU";
  b.y_label = "AR";
  b.y_max = 1;
  WriteImageRgb(path, StackPanels({DrawLinePlot(accuracy, a), DrawLinePlot(ar, b)}, 2));
}

}  // namespace

ModelEvaluationOptions::ModelEvaluationOptions() {
  // BOP-like queries: 640x480, objects of 90-220 px, no colour augmentation (validation.h does the same).
  scene.width = 640;
  scene.height = 480;
  scene.fx_min = 500;
  scene.fx_max = 1100;
  scene.object_size_min_px = 90;
  scene.object_size_max_px = 220;
  scene.max_offset_px = 120;
  scene.color_augmentation = false;
}

void ModelEvaluationOptions::Check() const {
  GP_CHECK(!weights.empty()) << "ModelEvaluationOptions.weights is empty";
  GP_CHECK(FileExists(weights)) << "weight file '" << weights << "' does not exist";
  GP_CHECK(DirExists(models_root)) << "models directory '" << models_root << "' does not exist";
  GP_CHECK(!object_sets.empty()) << "ModelEvaluationOptions.object_sets is empty";
  GP_CHECK(queries_per_object >= 1) << "queries_per_object must be >= 1, got " << queries_per_object;
  GP_CHECK(max_objects_per_set >= 0) << "max_objects_per_set must be >= 0, got " << max_objects_per_set;
  for (double iou : mask_ious) GP_CHECK(iou > 0 && iou < 1) << "mask IoU " << iou << " must be in (0, 1)";
  GP_CHECK(speed_detections >= 1) << "speed_detections must be >= 1, got " << speed_detections;
  if (!example_dir.empty()) {
    GP_CHECK(FileExists(JoinPaths(example_dir, "example.json")))
        << "example folder '" << example_dir << "' has no example.json";
  }
  scene.Check();
  network.Check();
}

ExampleImage LoadExampleImage(const std::string& dir) {
  const std::string json_path = JoinPaths(dir, "example.json");
  const nlohmann::json example = ReadJsonFile(json_path);
  ExampleImage out;
  try {
    const int obj_id = example.at("obj_id").get<int>(), im_id = example.at("im_id").get<int>();
    const int gt_id = example.at("gt_id").get<int>();
    char stem[64], image_name[64], mask_name[64];
    std::snprintf(stem, sizeof(stem), "obj_%06d", obj_id);
    std::snprintf(image_name, sizeof(image_name), "rgb_%06d.png", im_id);
    std::snprintf(mask_name, sizeof(mask_name), "mask_visib_%06d_%06d.png", im_id, gt_id);
    out.name = "LM-O scene " + std::to_string(example.at("scene_id").get<int>()) + " image " + std::to_string(im_id) +
               " " + stem;
    out.mesh_path = JoinPaths(dir, std::string(stem) + ".ply");
    const std::vector<double> K = example.at("cam_K").get<std::vector<double>>();
    const std::vector<double> Rv = example.at("cam_R_m2c").get<std::vector<double>>();
    const std::vector<double> tv = example.at("cam_t_m2c").get<std::vector<double>>();
    GP_CHECK(K.size() == 9 && Rv.size() == 9 && tv.size() == 3) << "cam_K / cam_R_m2c / cam_t_m2c have wrong sizes";
    out.cam_from_obj.rotation << Rv[0], Rv[1], Rv[2], Rv[3], Rv[4], Rv[5], Rv[6], Rv[7], Rv[8];
    out.cam_from_obj.translation = Eigen::Vector3d(tv[0], tv[1], tv[2]);
    out.diameter_mm = example.at("model_info").at("diameter").get<double>();
    const std::string image_path = JoinPaths(dir, image_name), mask_path = JoinPaths(dir, mask_name);
    const cv::Mat bgr = cv::imread(image_path, cv::IMREAD_COLOR);
    GP_CHECK(!bgr.empty()) << "cannot read the example image '" << image_path << "'";
    cv::cvtColor(bgr, out.rgb, cv::COLOR_BGR2RGB);
    out.mask = cv::imread(mask_path, cv::IMREAD_GRAYSCALE);
    GP_CHECK(!out.mask.empty()) << "cannot read the example mask '" << mask_path << "'";
    GP_CHECK(out.mask.size() == out.rgb.size()) << "'" << mask_path << "' and '" << image_path << "' differ in size";
    out.camera = CameraIntrinsics(K[0], K[4], K[2], K[5], out.rgb.cols, out.rgb.rows);
  } catch (const nlohmann::json::exception& e) {
    GP_THROW() << "'" << json_path << "': " << e.what();
  }
  MeshLoadOptions load;
  load.units = MeshUnits::kMillimetres;  // BOP models are in mm
  out.mesh = LoadMesh(out.mesh_path, load);
  return out;
}

PoseErrors ComputePoseErrors(const Rigid3d& estimate, const Rigid3d& ground_truth, const Eigen::Matrix3Xd& points,
                             double diameter_mm, const CameraIntrinsics& camera) {
  GP_CHECK(diameter_mm > 0) << "ComputePoseErrors: diameter must be > 0, got " << diameter_mm;
  const std::vector<SymmetryTransform> identity = {SymmetryTransform()};
  PoseErrors e;
  e.mssd_mm = Mssd(estimate.rotation, estimate.translation, ground_truth.rotation, ground_truth.translation, points,
                   identity);
  e.mssd_rel = e.mssd_mm / diameter_mm;
  e.mspd_px = Mspd(estimate.rotation, estimate.translation, ground_truth.rotation, ground_truth.translation,
                   camera.K(), points, identity);
  e.rotation_error_deg = RotationErrorDeg(estimate.rotation, ground_truth.rotation);
  e.translation_error_mm = TranslationError(estimate.translation, ground_truth.translation);
  return e;
}

const char* MaskDegradationName(MaskDegradation kind) {
  switch (kind) {
    case MaskDegradation::kErode: return "erode";
    case MaskDegradation::kDilate: return "dilate";
    case MaskDegradation::kCut: return "cut";
  }
  return "?";
}

double MaskIou(const cv::Mat& a, const cv::Mat& b) {
  GP_CHECK(a.size() == b.size() && a.type() == CV_8U && b.type() == CV_8U) << "MaskIou: masks differ in size/type";
  const int inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
  return uni > 0 ? static_cast<double>(inter) / uni : 1.0;
}

cv::Mat DegradeMask(const cv::Mat& mask, double target_iou, MaskDegradation kind, std::mt19937_64& rng, double* iou) {
  GP_CHECK(!mask.empty() && mask.type() == CV_8U) << "DegradeMask: mask must be a non-empty CV_8U image";
  GP_CHECK(target_iou > 0 && target_iou <= 1) << "DegradeMask: target IoU " << target_iou << " not in (0, 1]";
  const cv::Mat binary = mask > 0;
  GP_CHECK(cv::countNonZero(binary) > 0) << "DegradeMask: the mask is empty";
  cv::Mat best = binary.clone();
  double best_iou = 1;
  if (kind == MaskDegradation::kCut) {
    // Keep the pixels with (p - c) . d <= offset; bisection on the offset (IoU grows with it).
    std::uniform_real_distribution<double> u(0, 2 * M_PI);
    const double angle = u(rng);
    const double dx = std::cos(angle), dy = std::sin(angle);
    cv::Mat projection(binary.size(), CV_32F);
    for (int y = 0; y < binary.rows; ++y) {
      float* row = projection.ptr<float>(y);
      for (int x = 0; x < binary.cols; ++x) row[x] = static_cast<float>(x * dx + y * dy);
    }
    double lo = -std::hypot(binary.cols, binary.rows), hi = -lo;
    for (int it = 0; it < 40; ++it) {
      const double mid = 0.5 * (lo + hi);
      const cv::Mat cut = binary & (projection <= mid);
      const double value = MaskIou(cut, binary);
      if (std::abs(value - target_iou) < std::abs(best_iou - target_iou) && cv::countNonZero(cut) > 0) {
        best = cut;
        best_iou = value;
      }
      (value < target_iou ? lo : hi) = mid;
    }
  } else {
    // Radius search: IoU falls monotonically with the radius for both erosion and dilation.
    for (int radius = 1; radius <= 200; ++radius) {
      const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
      cv::Mat out;
      if (kind == MaskDegradation::kErode) {
        cv::erode(binary, out, kernel);
      } else {
        cv::dilate(binary, out, kernel);
      }
      if (cv::countNonZero(out) == 0) break;
      const double value = MaskIou(out, binary);
      if (std::abs(value - target_iou) < std::abs(best_iou - target_iou)) {
        best = out;
        best_iou = value;
      }
      if (value < target_iou) break;
    }
  }
  if (iou) *iou = best_iou;
  return best;
}

nlohmann::json ModelEvaluationReport::ToJson() const {
  nlohmann::json j;
  for (const auto& [set, conditions] : sets) {
    for (const ConditionMetrics& m : conditions) j["sets"][set].push_back(ConditionJson(m));
  }
  for (const RealImageResult& r : real_images) {
    j["real_images"].push_back({{"name", r.name}, {"success", r.success}, {"mssd_mm", r.mssd_mm},
                                {"mssd_rel", r.mssd_rel}, {"mspd_px", r.mspd_px},
                                {"rotation_error_deg", r.rotation_error_deg},
                                {"translation_error_mm", r.translation_error_mm}, {"score", r.score},
                                {"pose", r.pose}});
  }
  j["speed"] = {{"num_objects", speed.num_objects},       {"num_detections", speed.num_detections},
                {"onboarding_s", speed.onboarding_s},     {"onboarding_render_s", speed.onboarding_render_s},
                {"onboarding_ae_s", speed.onboarding_ae_s}, {"onboarding_ist_s", speed.onboarding_ist_s},
                {"estimate_ms", speed.estimate_ms},       {"preprocess_ms", speed.preprocess_ms},
                {"ae_ms", speed.ae_ms},                   {"retrieval_ms", speed.retrieval_ms},
                {"ist_ms", speed.ist_ms},                 {"ransac_ms", speed.ransac_ms}};
  j["weights"] = weights_info;
  return j;
}

std::string ModelEvaluationReport::Markdown() const {
  std::ostringstream s;
  s << "| set | mask | mean IoU | queries | top-1 < 20° | top-5 < 20° | median view err (°) | median in-plane err (°) "
       "| median scale err (%) | AR_MSSD | AR_MSPD | MSSD recall @0.1d | MSPD recall @10px |\n"
       "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [set, conditions] : sets) {
    for (const ConditionMetrics& m : conditions) {
      s << "| " << set << " | " << m.condition << " | " << Fixed(m.mean_iou, 3) << " | " << m.num_queries << " | "
        << Fixed(100 * m.top1_accuracy, 1) << " % | " << Fixed(100 * m.top5_accuracy, 1) << " % | "
        << Fixed(m.median_viewpoint_error_deg, 1) << " | " << Fixed(m.median_inplane_error_deg, 1) << " | "
        << Fixed(100 * m.median_scale_error, 1) << " | " << Fixed(m.ar_mssd, 3) << " | " << Fixed(m.ar_mspd, 3)
        << " | " << Fixed(m.mssd_recall.size() > 1 ? m.mssd_recall[1] : 0, 3) << " | "
        << Fixed(m.mspd_recall.size() > 1 ? m.mspd_recall[1] : 0, 3) << " |\n";
    }
  }
  if (!real_images.empty()) {
    s << "\n| real image | success | MSSD (mm) | MSSD / d | MSPD (px) | rotation err (°) | translation err (mm) |\n"
         "|---|---|---|---|---|---|---|\n";
    for (const RealImageResult& r : real_images) {
      s << "| " << r.name << " | " << (r.success ? "yes" : "no") << " | " << Fixed(r.mssd_mm, 1) << " | "
        << Fixed(r.mssd_rel, 3) << " | " << Fixed(r.mspd_px, 1) << " | " << Fixed(r.rotation_error_deg, 1) << " | "
        << Fixed(r.translation_error_mm, 1) << " |\n";
    }
  }
  s << "\n| speed (median) | value |\n|---|---|\n"
    << "| onboarding per object (s) | " << Fixed(speed.onboarding_s, 2) << " (render " << Fixed(speed.onboarding_render_s, 2)
    << ", F_ae " << Fixed(speed.onboarding_ae_s, 2) << ", F_ist " << Fixed(speed.onboarding_ist_s, 2) << "; "
    << speed.num_objects << " objects) |\n"
    << "| coarse pose per detection (ms) | " << Fixed(speed.estimate_ms, 1) << " (preprocess "
    << Fixed(speed.preprocess_ms, 1) << ", F_ae " << Fixed(speed.ae_ms, 1) << ", retrieval " << Fixed(speed.retrieval_ms, 1)
    << ", F_ist + heads " << Fixed(speed.ist_ms, 1) << ", RANSAC + recovery " << Fixed(speed.ransac_ms, 1) << "; "
    << speed.num_detections << " detections) |\n";
  return s.str();
}

ModelEvaluationReport EvaluateModel(const ModelEvaluationOptions& options) {
  options.Check();
  ModelEvaluationReport report;
  {
    const WeightFile weights = ReadWeightFile(options.weights);
    report.weights_info = {{"path", options.weights},
                           {"architecture", ToJson(weights.architecture)},
                           {"ae_parameters", weights.architecture.has_ae ? NumParameters(weights.architecture.ae) : 0},
                           {"ist_parameters", weights.architecture.has_ist ? NumParameters(weights.architecture.ist) : 0},
                           {"step", weights.provenance.value("step", -1)}};
  }
  PoseEstimatorOptions estimator_options;
  estimator_options.weights = options.weights;
  estimator_options.network = options.network;
  estimator_options.onboarding = options.onboarding;
  estimator_options.onboarding.show_progress = false;  // one bar for the whole evaluation
  std::unique_ptr<PoseEstimator> estimator = PoseEstimator::Create(estimator_options);
  if (!options.out_dir.empty()) CreateDirs(options.out_dir);

  std::vector<QueryResult> all_rows;
  std::vector<double> onboard_total, onboard_render, onboard_ae, onboard_ist;
  std::vector<EstimateTimings> speed_samples;
  for (size_t set_index = 0; set_index < options.object_sets.size(); ++set_index) {
    const std::string& set = options.object_sets[set_index];
    std::vector<EvalObject> objects = LoadObjectSet(set, options);
    std::vector<TriangleMesh> meshes;
    for (const EvalObject& o : objects) meshes.push_back(o.mesh);
    PairSampler sampler(std::make_shared<InMemoryMeshSource>(std::move(meshes)), options.scene);
    std::map<std::string, std::vector<QueryResult>> by_condition;
    ProgressBar bar("evaluating " + set, static_cast<int>(objects.size()) * options.queries_per_object,
                    options.progress_bar);
    for (size_t oi = 0; oi < objects.size(); ++oi) {
      const EvalObject& object = objects[oi];
      OnboardingReport onboarding;
      const TemplateBank bank = estimator->Onboard(object.mesh, object.name, &onboarding);
      onboard_total.push_back(onboarding.total_seconds);
      onboard_render.push_back(onboarding.render_seconds + onboarding.crop_seconds);
      onboard_ae.push_back(onboarding.ae_seconds);
      onboard_ist.push_back(onboarding.ist_seconds);
      for (int q = 0; q < options.queries_per_object; ++q) {
        std::mt19937_64 rng(SampleSeed(options.seed + 1000003 * set_index, oi * 100003 + q));
        QueryScene scene;
        bool ok = false;
        for (int attempt = 0; attempt < options.scene.max_attempts && !ok; ++attempt) {
          ok = sampler.RenderQueryScene(static_cast<int>(oi), rng, &scene);
        }
        GP_CHECK(ok) << "no visible query of " << object.name << " after " << options.scene.max_attempts << " draws";
        std::vector<std::pair<std::string, double>> conditions = {{"gt", 1.0}};
        for (double iou : options.mask_ious) {
          char name[32];
          std::snprintf(name, sizeof(name), "iou_%.2f", iou);
          conditions.emplace_back(name, iou);
        }
        for (const auto& [condition, target] : conditions) {
          Detection detection;
          double iou = 1;
          std::string degradation = "none";
          if (target < 1) {
            const MaskDegradation kind = static_cast<MaskDegradation>(std::uniform_int_distribution<int>(0, 2)(rng));
            detection.mask = DegradeMask(scene.mask, target, kind, rng, &iou);
            degradation = MaskDegradationName(kind);
          } else {
            detection.mask = scene.mask;
          }
          const EstimateReport estimate = estimator->Estimate(scene.rgb, detection, scene.camera, bank);
          QueryResult row = Score(estimate, bank, object, scene);
          row.set = set;
          row.object = object.name;
          row.condition = condition;
          row.query = q;
          row.iou = iou;
          row.degradation = degradation;
          row.visible_fraction = scene.visible_fraction;
          if (target == 1.0 && static_cast<int>(speed_samples.size()) < options.speed_detections) {
            speed_samples.push_back(estimate.timings);
          }
          by_condition[condition].push_back(row);
          all_rows.push_back(row);
        }
        bar.Tick();
      }
    }
    bar.Finish();
    std::vector<ConditionMetrics>& metrics = report.sets[set];
    metrics.push_back(Aggregate("gt", 1.0, by_condition["gt"]));
    for (double iou : options.mask_ious) {
      char name[32];
      std::snprintf(name, sizeof(name), "iou_%.2f", iou);
      metrics.push_back(Aggregate(name, iou, by_condition[name]));
    }
  }

  if (!options.example_dir.empty()) report.real_images.push_back(EvaluateExample(*estimator, options.example_dir));

  SpeedResult& speed = report.speed;
  speed.num_objects = static_cast<int>(onboard_total.size());
  speed.onboarding_s = Median(onboard_total);
  speed.onboarding_render_s = Median(onboard_render);
  speed.onboarding_ae_s = Median(onboard_ae);
  speed.onboarding_ist_s = Median(onboard_ist);
  speed.num_detections = static_cast<int>(speed_samples.size());
  auto median_of = [&](double EstimateTimings::*field) {
    std::vector<double> v;
    for (const EstimateTimings& t : speed_samples) v.push_back(t.*field);
    return Median(v);
  };
  speed.estimate_ms = median_of(&EstimateTimings::total_ms);
  speed.preprocess_ms = median_of(&EstimateTimings::preprocess_ms);
  speed.ae_ms = median_of(&EstimateTimings::ae_ms);
  speed.retrieval_ms = median_of(&EstimateTimings::retrieval_ms);
  speed.ist_ms = median_of(&EstimateTimings::ist_ms);
  speed.ransac_ms = median_of(&EstimateTimings::ransac_ms);

  if (!options.out_dir.empty()) {
    std::ostringstream csv;
    csv << "set,object,query,condition,degradation,mask_iou,visible_fraction,success,top1_view_err_deg,"
           "best5_view_err_deg,final_view_err_deg,inplane_err_deg,scale_err,mssd_rel,mspd_px,total_ms\n";
    for (const QueryResult& r : all_rows) {
      csv << r.set << "," << r.object << "," << r.query << "," << r.condition << "," << r.degradation << "," << r.iou
          << "," << r.visible_fraction << "," << r.success << "," << r.top1_view_err << "," << r.best5_view_err << ","
          << r.final_view_err << "," << r.inplane_err << "," << r.scale_err << "," << r.mssd_rel << "," << r.mspd_px
          << "," << r.timings.total_ms << "\n";
    }
    WriteTextFile(JoinPaths(options.out_dir, "queries.csv"), csv.str());
    WriteJsonFile(JoinPaths(options.out_dir, "report.json"), report.ToJson());
    WriteTextFile(JoinPaths(options.out_dir, "report.md"), report.Markdown());
    WriteIouPlot(report, JoinPaths(options.out_dir, "mask_iou.png"));
  }
  return report;
}

}  // namespace gigapose
