#include "gigapose/model_eval/model_evaluation.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/bop/example_image.h"
#include "gigapose/estimators/silhouette_score.h"
#include "gigapose/eval/pose_error.h"
#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/template_poses.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/nn/network_architecture.h"
#include "gigapose/nn/weight_file.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/model_eval/evaluation_objects.h"
#include "gigapose/train/keypoint_sampler.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/progress_bar.h"
#include "gigapose/util/statistics.h"

namespace gigapose {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kViewThresholdDeg = 20.0;

double WrappedAngleDeg(double a, double b) {
  double d = std::fmod(std::abs(a - b), 2 * M_PI);
  if (d > M_PI) d = 2 * M_PI - d;
  return d * 180.0 / M_PI;
}

// The GT pose composed with every symmetry transformation of the object (identity first).
std::vector<Rigid3d> SymmetricPoses(const Rigid3d& gt, const std::vector<SymmetryTransform>& symmetries) {
  std::vector<Rigid3d> poses;
  for (const SymmetryTransform& s : symmetries) {
    poses.emplace_back(gt.rotation * s.R, gt.translation + gt.rotation * s.t);
  }
  if (poses.empty()) poses.push_back(gt);
  return poses;
}

// The smallest viewpoint error (along the rays) of a template against the symmetric GT poses; *best = its index.
double SymmetricViewError(const Rigid3d& template_pose, const std::vector<Rigid3d>& gt_poses, size_t* best = nullptr) {
  double error = kInf;
  for (size_t i = 0; i < gt_poses.size(); ++i) {
    const double e = ViewingAngleAlongRayDeg(template_pose, gt_poses[i]);
    if (e < error) {
      error = e;
      if (best) *best = i;
    }
  }
  return error;
}

// The factors of a scene (EvaluatedQuery's scene fields).
void SetSceneFactors(const QueryScene& scene, const EvalObject& object, const std::vector<Rigid3d>& templates,
                     EvaluatedQuery* row) {
  const Rigid3d& gt = scene.cam_from_obj;
  const Rigid3d& nearest = templates[NearestTemplateIndex(templates, OnAxisPose(gt).rotation)];
  const double inplane = InplaneAngleAlongRay(gt, nearest) * 180.0 / M_PI;
  row->inplane_deg = std::min(inplane, 360.0 - inplane);
  row->off_axis_deg = std::acos(std::clamp(gt.translation.normalized().z(), -1.0, 1.0)) * 180.0 / M_PI;
  row->size_px = scene.camera.fx * object.diameter_mm / gt.translation.z();
  row->visible_fraction = scene.visible_fraction;
  row->num_occluders = scene.num_occluders;
  row->flat_light = scene.flat_light;
}

// What ranks hypothesis `h` of `report`, and its template's view error `view_err`. Its pose's MSSD / MSPD are left
// to queries.csv (the first hypothesis's): with T-LESS's symmetries they would cost more than the estimate.
EvaluatedHypothesis ScoreHypothesis(const PoseHypothesis& h, double view_err, const EstimateReport& report,
                                    const TemplateBank& bank) {
  EvaluatedHypothesis e;
  e.template_id = h.template_id;
  e.retrieval_rank = h.retrieval_rank;
  e.score = h.score;
  e.retrieval_score = h.retrieval_score;
  e.num_inliers = h.num_inliers;
  e.num_correspondences = h.num_correspondences;
  e.query_rotation_deg = h.query_rotation_deg;
  e.silhouette_iou = AlignedSilhouetteIoU(bank.Mask(h.template_id), h.query_crop_from_template_crop,
                                          report.query_crop_mask, kCropSize);
  e.view_err = view_err;
  return e;
}

// The row of `base` (set, object, distribution, query and scene factors) with the errors of `report`.
EvaluatedQuery Score(const EstimateReport& report, const TemplateBank& bank, const EvalObject& object,
                     const QueryScene& scene, const EvaluatedQuery& base) {
  EvaluatedQuery r = base;
  r.top1_view_err = r.best5_view_err = r.final_view_err = kInf;
  r.inplane_err = r.scale_err = kNaN;
  r.mssd_rel = r.mspd_px = kInf;
  r.success = report.success && !report.hypotheses.empty();
  r.timings = report.timings;
  if (!report.angle_search_deg.empty()) r.angle_search_deg = report.angle_search_deg[0];
  const std::vector<Rigid3d> gt_poses = SymmetricPoses(scene.cam_from_obj, object.symmetries);
  for (const PoseHypothesis& h : report.hypotheses) {
    if (h.template_id < 0) continue;
    const double err = SymmetricViewError(bank.poses[h.template_id], gt_poses);
    r.best5_view_err = std::min(r.best5_view_err, err);
    if (h.retrieval_rank == 0) r.top1_view_err = err;
    r.hypotheses.push_back(ScoreHypothesis(h, err, report, bank));
  }
  if (!r.success) return r;
  const PoseHypothesis& top = report.hypotheses[0];
  r.query_rotation_deg = top.query_rotation_deg;
  size_t best = 0;
  r.final_view_err = SymmetricViewError(bank.poses[top.template_id], gt_poses, &best);
  if (r.final_view_err < kViewThresholdDeg) {
    CropView query, templ;
    query.crop_from_image = report.query_crop_from_image;
    query.camera = scene.camera;
    query.cam_from_obj = gt_poses[best];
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
  const PoseErrors errors = ComputePoseErrors(top.cam_from_obj, scene.cam_from_obj, object.points, object.diameter_mm,
                                              scene.camera, object.symmetries);
  r.mssd_rel = errors.mssd_rel;
  r.mspd_px = errors.mspd_px * (640.0 / scene.camera.width);  // BOP19 scales MSPD to a 640-px-wide image
  return r;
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

std::string ConditionName(double iou) {
  if (iou >= 1.0) return "gt";
  char name[32];
  std::snprintf(name, sizeof(name), "iou_%.2f", iou);
  return name;
}

// Renders one visible query of object `oi` from `seed` (redraws as the sampler asks).
QueryScene RenderScene(PairSampler& sampler, int oi, uint64_t seed, const EvalObject& object, int max_attempts) {
  std::mt19937_64 rng(seed);
  QueryScene scene;
  for (int attempt = 0; attempt < max_attempts; ++attempt) {
    if (sampler.RenderQueryScene(oi, rng, &scene)) return scene;
  }
  GP_THROW() << "no visible query of " << object.name << " after " << max_attempts << " draws";
}

// Runs the estimator on a scene under every mask condition (or only the GT mask); appends the rows.
// A refiner of `mesh` over the estimator's networks, or none when `refine` is Off().
std::unique_ptr<PoseRefiner> MakeRefiner(const RefinementOptions& refine, const TriangleMesh& mesh,
                                         PoseEstimator& estimator) {
  if (refine.iterations == 0 && refine.hypotheses <= 1) return nullptr;
  return std::make_unique<PoseRefiner>(mesh, estimator.backend(), refine);
}

// With `refiner`, the best refined and verified hypothesis becomes the scored pose.
void EstimateScene(PoseEstimator& estimator, PoseRefiner* refiner, const TemplateBank& bank,
                   const EvalObject& object, const std::vector<Rigid3d>& templates, const QueryScene& scene,
                   const std::vector<double>& ious, uint64_t seed, EvaluatedQuery base,
                   std::vector<EvaluatedQuery>* rows) {
  std::mt19937_64 rng(seed ^ 0x9e3779b97f4a7c15ULL);
  SetSceneFactors(scene, object, templates, &base);
  std::vector<double> conditions = {1.0};
  conditions.insert(conditions.end(), ious.begin(), ious.end());
  for (double target : conditions) {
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
    EstimateReport estimate = estimator.Estimate(scene.rgb, detection, scene.camera, bank);
    if (refiner != nullptr && estimate.success) {
      AdoptBestRefinement(refiner->RefineHypotheses(estimate, detection.mask, scene.camera), &estimate);
    }
    EvaluatedQuery row = Score(estimate, bank, object, scene, base);
    row.condition = ConditionName(target);
    row.iou = iou;
    row.degradation = degradation;
    rows->push_back(row);
  }
}

}  // namespace

ModelEvaluationOptions::ModelEvaluationOptions() {
  // BOP-like queries: 640x480, objects of 90-220 px, no colour augmentation (validation.h does the same); a
  // quarter of them lit flat like the templates.
  scene.width = 640;
  scene.height = 480;
  scene.fx_min = 500;
  scene.fx_max = 1100;
  scene.object_size_min_px = 90;
  scene.object_size_max_px = 220;
  scene.max_offset_px = 120;
  scene.color_augmentation = false;
  scene.flat_light_probability = 0.25;
}

void ModelEvaluationOptions::Check() const {
  GP_CHECK(!estimator.weights.empty()) << "ModelEvaluationOptions.estimator.weights is empty";
  GP_CHECK(FileExists(estimator.weights)) << "weight file '" << estimator.weights << "' does not exist";
  GP_CHECK(!object_sets.empty()) << "ModelEvaluationOptions.object_sets is empty";
  estimator.Check();
  for (const std::string& spec : object_sets) {
    const ObjectSetSpec s = ParseObjectSetSpec(spec, models_root);
    GP_CHECK(DirExists(s.dir)) << "models directory '" << s.dir << "' of object set '" << s.name << "' does not exist";
  }
  GP_CHECK(queries_per_object >= 0) << "queries_per_object must be >= 0, got " << queries_per_object;
  GP_CHECK(max_objects_per_set >= 0) << "max_objects_per_set must be >= 0, got " << max_objects_per_set;
  for (const std::string& d : distributions) {
    GP_CHECK(d == "uniform" || d == "upright") << "distribution '" << d << "' is not uniform or upright";
  }
  GP_CHECK(sweep_scenes_per_object >= 0) << "sweep_scenes_per_object must be >= 0, got " << sweep_scenes_per_object;
  GP_CHECK(queries_per_object > 0 || sweep_scenes_per_object > 0) << "nothing to evaluate: no query and no sweep";
  for (double iou : mask_ious) GP_CHECK(iou > 0 && iou < 1) << "mask IoU " << iou << " must be in (0, 1)";
  GP_CHECK(speed_detections >= 1) << "speed_detections must be >= 1, got " << speed_detections;
  if (!example_dir.empty()) {
    GP_CHECK(FileExists(JoinPaths(example_dir, "example.json")))
        << "example folder '" << example_dir << "' has no example.json";
  }
  symmetry_detection.Check();
  scene.Check();
  refine.Check();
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

namespace {

// The weight file's summary in the report: path, architecture, parameter counts, training step.
nlohmann::json WeightsInfo(const std::string& path) {
  const WeightFile weights = ReadWeightFile(path);
  return {{"path", path},
          {"architecture", ToJson(weights.architecture)},
          {"ae_parameters", weights.architecture.has_ae ? NumParameters(weights.architecture.ae) : 0},
          {"ist_parameters", weights.architecture.has_ist ? NumParameters(weights.architecture.ist) : 0},
          {"step", weights.provenance.value("step", -1)}};
}

// One object set's rows aggregated into the report: metrics per distribution and mask condition, factor bins and
// the in-plane sweep (with its range in accuracy points and that range's noise).
void AggregateSet(const std::string& name, const std::vector<EvaluatedQuery>& rows,
                  const ModelEvaluationOptions& options, ModelEvaluationReport* report) {
  std::vector<ConditionMetrics>& metrics = report->sets[name];
  std::vector<double> conditions = {1.0};
  conditions.insert(conditions.end(), options.mask_ious.begin(), options.mask_ious.end());
  for (const std::string& distribution : options.distributions) {
    for (double target : conditions) {
      std::vector<EvaluatedQuery> in;
      for (const EvaluatedQuery& r : rows) {
        if (r.distribution == distribution && r.condition == ConditionName(target)) in.push_back(r);
      }
      metrics.push_back(AggregateQueries(distribution, ConditionName(target), target, in));
    }
  }
  report->factors[name] = FactorBins(rows);
  if (options.sweep_scenes_per_object > 0) {
    report->inplane_sweep[name] = SweepBins(rows, options.sweep_angles_deg);
    report->inplane_sweep_flatness[name] = MeasureSweepFlatness(rows, options.sweep_angles_deg);
  }
}

}  // namespace

namespace {

// The set's objects, and per object what its errors honour (report.object_symmetries).
std::vector<EvalObject> LoadEvaluationSet(const ObjectSetSpec& spec, const ModelEvaluationOptions& options,
                                          nlohmann::json* symmetry_list) {
  ObjectSetOptions set_options;
  set_options.max_objects = options.max_objects_per_set;
  set_options.detect_symmetries = options.detect_symmetries;
  set_options.symmetry_detection = options.symmetry_detection;
  std::vector<EvalObject> objects = LoadObjectSet(spec, set_options);
  *symmetry_list = nlohmann::json::array();
  for (const EvalObject& o : objects) {
    symmetry_list->push_back({{"name", o.name}, {"symmetry_source", o.symmetry_source},
                              {"discrete", o.num_discrete_symmetries}, {"continuous", o.num_continuous_symmetries}});
  }
  return objects;
}

// The estimator an evaluation runs: options.estimator without its own progress bar.
PoseEstimatorOptions EstimatorOptions(const ModelEvaluationOptions& options) {
  PoseEstimatorOptions estimator = options.estimator;
  estimator.onboarding.show_progress = false;  // one bar for the whole evaluation
  return estimator;
}

// What the estimator runs, resolved against the weight file's recommendations, into the report.
void RecordEstimatorSettings(const PoseEstimator& estimator, const ModelEvaluationOptions& options,
                             ModelEvaluationReport* report) {
  report->query_rotations = estimator.query_rotations();
  report->canonical_crops = estimator.canonical_crops();
  report->angle_search = estimator.angle_search();
  report->angle_search_grid = options.estimator.angle_search_grid;
  report->angle_search_views = options.estimator.angle_search_views;
  report->angle_search_keep_crop0 = options.estimator.angle_search_keep_crop0;
  report->angle_search_scoring = options.estimator.angle_search_scoring;
  report->canonical_reuse_deg = options.estimator.canonical_reuse_deg;
  report->similarity_bf16 = estimator.similarity_options().bf16;
  report->refine_translation = estimator.coarse_options().ransac.refine_translation;
  report->correct_off_axis = estimator.coarse_options().recovery.correct_off_axis;
}

}  // namespace

ModelEvaluationReport EvaluateModel(const ModelEvaluationOptions& options) {
  options.Check();
  ModelEvaluationReport report;
  report.weights_info = WeightsInfo(options.estimator.weights);
  std::unique_ptr<PoseEstimator> estimator = PoseEstimator::Create(EstimatorOptions(options));
  RecordEstimatorSettings(*estimator, options, &report);
  const std::vector<Rigid3d> templates = TemplatePoses(options.estimator.onboarding.render.level, 400.0);

  std::vector<double> onboard_total, onboard_render, onboard_ae, onboard_ist, onboard_index;
  std::vector<EstimateTimings> speed_samples;
  for (size_t set_index = 0; set_index < options.object_sets.size(); ++set_index) {
    const ObjectSetSpec spec = ParseObjectSetSpec(options.object_sets[set_index], options.models_root);
    std::vector<EvalObject> objects = LoadEvaluationSet(spec, options, &report.object_symmetries[spec.name]);
    std::vector<TriangleMesh> meshes;
    for (const EvalObject& o : objects) meshes.push_back(o.mesh);
    PairSamplerOptions scene_options = options.scene;
    scene_options.template_level = options.estimator.onboarding.render.level;  // "nearest template" = one of the bank's
    PairSampler sampler(std::make_shared<InMemoryMeshSource>(std::move(meshes)), scene_options);
    const int per_object = options.queries_per_object * static_cast<int>(options.distributions.size()) +
                           options.sweep_scenes_per_object;
    ProgressBar bar("evaluating " + spec.name, static_cast<int>(objects.size()) * per_object, options.progress_bar);
    std::vector<EvaluatedQuery> rows;
    for (size_t oi = 0; oi < objects.size(); ++oi) {
      const EvalObject& object = objects[oi];
      OnboardingReport onboarding;
      const TemplateBank bank = estimator->Onboard(object.mesh, object.name, &onboarding);
      const std::unique_ptr<PoseRefiner> refiner = MakeRefiner(options.refine, object.mesh, *estimator);
      onboard_total.push_back(onboarding.total_seconds);
      onboard_render.push_back(onboarding.render_seconds + onboarding.crop_seconds);
      onboard_ae.push_back(onboarding.ae_seconds);
      onboard_ist.push_back(onboarding.ist_seconds);
      onboard_index.push_back(onboarding.search_index_seconds);
      EvaluatedQuery base;
      base.set = spec.name;
      base.object = object.name;
      for (size_t d = 0; d < options.distributions.size(); ++d) {
        base.distribution = options.distributions[d];
        sampler.set_inplane_mode(base.distribution, options.upright_scale_deg, 0.0);
        for (int q = 0; q < options.queries_per_object; ++q) {
          const uint64_t seed = SampleSeed(options.seed + 1000003 * set_index + 7919 * d, oi * 100003 + q);
          const QueryScene scene = RenderScene(sampler, static_cast<int>(oi), seed, object, options.scene.max_attempts);
          base.query = q;
          const size_t first = rows.size();
          EstimateScene(*estimator, refiner.get(), bank, object, templates, scene, options.mask_ious, seed, base,
                        &rows);
          if (base.distribution == "uniform" && static_cast<int>(speed_samples.size()) < options.speed_detections) {
            speed_samples.push_back(rows[first].timings);
          }
          bar.Tick();
        }
      }
      base.distribution = "sweep";
      for (int q = 0; q < options.sweep_scenes_per_object; ++q) {
        const uint64_t seed = SampleSeed(options.seed + 1000003 * set_index + 104729, oi * 100003 + q);
        base.query = q;
        for (double angle : options.sweep_angles_deg) {
          sampler.set_inplane_mode("fixed", options.upright_scale_deg, angle);
          const QueryScene scene = RenderScene(sampler, static_cast<int>(oi), seed, object, options.scene.max_attempts);
          base.sweep_angle_deg = angle;
          EstimateScene(*estimator, refiner.get(), bank, object, templates, scene, {}, seed, base, &rows);
        }
        bar.Tick();
      }
      base.sweep_angle_deg = 0;
    }
    bar.Finish();
    AggregateSet(spec.name, rows, options, &report);
    report.queries.insert(report.queries.end(), rows.begin(), rows.end());
  }

  if (!options.example_dir.empty()) report.real_images.push_back(EvaluateExample(*estimator, options.example_dir));

  SpeedResult& speed = report.speed;
  speed.num_objects = static_cast<int>(onboard_total.size());
  speed.onboarding_s = Median(onboard_total);
  speed.onboarding_render_s = Median(onboard_render);
  speed.onboarding_ae_s = Median(onboard_ae);
  speed.onboarding_ist_s = Median(onboard_ist);
  speed.onboarding_search_index_s = Median(onboard_index);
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
  if (!options.out_dir.empty()) WriteEvaluationFiles(report, options.out_dir);
  return report;
}

}  // namespace gigapose
