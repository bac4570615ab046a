#include "gigapose/pipeline/bop_inference.h"

#include "gigapose/bop/detections.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <map>
#include <set>
#include <utility>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/bop/results_csv.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/pipeline/bop_resume.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/progress_bar.h"
#include "gigapose/util/timer.h"

namespace gigapose {
namespace {

using ImageKey = BopImageKey;

std::string DatasetFolderName(std::string dir) {
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  const size_t slash = dir.find_last_of('/');
  return slash == std::string::npos ? dir : dir.substr(slash + 1);
}

constexpr const char* kHypothesesHeader =
    "scene_id,im_id,obj_id,instance_id,hypothesis,template_id,query_rotation_deg,coarse_score,retrieval_score,"
    "num_inliers,num_correspondences,refined,rejected,mask_iou,feature_agreement,inlier_ratio,depth_agreement,"
    "icp_iterations,verification_score,refinement_ms\n";

// One estimated detection: the coarse report and, when refining, the verified candidates.
struct Candidate {
  const InferenceDetection* detection = nullptr;
  EstimateReport report;
  std::optional<MultiHypothesisReport> refined;
  double score() const { return refined && refined->Best() ? refined->Best()->verification.score : report.hypotheses[0].score; }
};

// The written hypotheses of a kept detection: (pose, score, coarse hypothesis, verified candidate or null).
struct WrittenHypothesis {
  Rigid3d pose;
  double score = 0;
  const PoseHypothesis* coarse = nullptr;
  const RefinedHypothesis* verified = nullptr;
};

std::vector<WrittenHypothesis> WrittenHypotheses(const Candidate& c) {
  std::vector<WrittenHypothesis> out;
  if (c.refined) {
    for (const RefinedHypothesis& r : c.refined->candidates) {
      out.push_back({r.cam_from_obj, r.verification.score, &c.report.hypotheses[r.hypothesis], &r});
    }
    std::stable_sort(out.begin(), out.end(), [](const WrittenHypothesis& a, const WrittenHypothesis& b) {
      return a.score > b.score;
    });
    return out;
  }
  for (const PoseHypothesis& h : c.report.hypotheses) out.push_back({h.cam_from_obj, h.score, &h, nullptr});
  return out;
}

std::string HypothesisLine(const BopEstimate& e, int index, const WrittenHypothesis& w) {
  char buffer[512];
  const PoseHypothesis& h = *w.coarse;
  std::snprintf(buffer, sizeof(buffer), "%d,%d,%d,%d,%d,%d,%.1f,%.6f,%.6f,%d,%d", e.scene_id, e.im_id, e.obj_id,
                e.instance_id, index, h.template_id, h.query_rotation_deg, h.score, h.retrieval_score, h.num_inliers,
                h.num_correspondences);
  std::string line = buffer;
  if (w.verified) {
    const Verification& v = w.verified->verification;
    std::snprintf(buffer, sizeof(buffer), ",%d,%d,%.6f,%.6f,%.6f,%.6f,%d,%.6f,%.2f",
                  w.verified->refinement.refined ? 1 : 0, w.verified->rejected ? 1 : 0, v.mask_iou, v.feature_agreement,
                  v.inlier_ratio, v.depth_agreement, w.verified->icp_iterations, v.score, w.verified->refinement.total_ms);
    line += buffer;
  } else {
    line += ",,,,,,,,,";
  }
  return line + "\n";
}

// Everything one run of RunBopInference works with.
class BopInferenceRun {
 public:
  BopInferenceRun(const BopInferenceOptions& options, const BopInferenceHooks& hooks)
      : options_(options), hooks_(hooks), use_hooks_(static_cast<bool>(hooks.backend_for_object)) {}
  BopInferenceReport Run();

 private:
  struct ObjectState {
    PoseEstimator* estimator = nullptr;
    TemplateBank bank;
    std::unique_ptr<TriangleMesh> mesh;
    std::unique_ptr<PoseRefiner> refiner;  // when refining
  };
  void LoadInputs();
  std::vector<ImageKey> Resume();
  void PrepareObjects(const std::vector<ImageKey>& todo);
  void PrepareObject(int obj_id);
  std::optional<Candidate> EstimateDetection(const cv::Mat& rgb, const cv::Mat& depth, const CameraIntrinsics& camera,
                                             const InferenceDetection& d, int obj_id, const ImageKey& key,
                                             double* ms);
  void ProcessImage(const ImageKey& key);
  void Warn(const std::string& message, bool log);

  const BopInferenceOptions& options_;
  const BopInferenceHooks& hooks_;
  const bool use_hooks_;
  BopInferenceReport report_;
  std::unique_ptr<BopDataset> dataset_;
  std::map<ImageKey, std::vector<const InferenceDetection*>> image_detections_;
  std::map<ImageKey, std::vector<const BopTarget*>> image_targets_;  // sorted by (scene, im)
  std::vector<BopTarget> targets_;
  InferenceDetections detections_;
  int max_per_target_ = 16;
  std::unique_ptr<PoseEstimator> shared_estimator_;
  std::map<int, std::unique_ptr<PoseEstimator>> object_estimators_;
  std::map<int, ObjectState> objects_;
  int logged_failures_ = 0;
};

void BopInferenceRun::Warn(const std::string& message, bool log) {
  report_.warnings.push_back(message);
  if (log && logged_failures_++ < 10) {
    GP_LOG(WARNING) << message;
  }
}

void BopInferenceRun::LoadInputs() {
  BopDatasetOptions dataset_options;
  dataset_options.split = options_.split;
  dataset_ = std::make_unique<BopDataset>(options_.dataset_dir, dataset_options);
  targets_ = dataset_->ReadTargets(options_.targets_path);
  detections_ = ReadInferenceDetections(options_.detections_path);
  report_.targets = static_cast<int>(targets_.size());
  report_.detections_read = static_cast<int>(detections_.detections.size());
  report_.empty_masks = detections_.empty_masks;
  if (detections_.empty_masks > 0) {
    Warn("skipped " + std::to_string(detections_.empty_masks) + " detection(s) with an empty mask in '" +
             options_.detections_path + "'",
         false);
    GP_LOG(WARNING) << report_.warnings.back();
  }
  for (const std::string& w : detections_.warnings) report_.warnings.push_back(w);
  // Every object named by a target or a detection needs a model.
  for (const InferenceDetection& d : detections_.detections) {
    GP_CHECK(FileExists(dataset_->ModelPath(d.obj_id, false)))
        << "'" << options_.detections_path << "' entry " << d.index << " names object " << d.obj_id << " (scene "
        << d.scene_id << ", image " << d.im_id << ") which has no model '" << dataset_->ModelPath(d.obj_id, false)
        << "'";
    image_detections_[{d.scene_id, d.im_id}].push_back(&d);
  }
  for (const BopTarget& t : targets_) {
    GP_CHECK(FileExists(dataset_->ModelPath(t.obj_id, false)))
        << "target object " << t.obj_id << " has no model '" << dataset_->ModelPath(t.obj_id, false) << "'";
    image_targets_[{t.scene_id, t.im_id}].push_back(&t);
  }
  max_per_target_ = options_.max_detections_per_target > 0
                        ? options_.max_detections_per_target
                        : (DatasetFolderName(options_.dataset_dir) == "icbin" ? 32 : 16);
}

// Rewrites the outputs to the rows of the complete images; returns the images of this shard still to do.
std::vector<ImageKey> BopInferenceRun::Resume() {
  const ResumeState resume = PrepareResume(report_.csv_path, report_.multi_csv_path);
  report_.rows_dropped_on_resume = resume.dropped;
  const std::string side = HypothesesPath(report_.csv_path);
  const std::string side_text = FileExists(side) && FileExists(report_.csv_path) ? CompleteHypothesisLines(side, resume, kHypothesesHeader)
                                                                                 : std::string(kHypothesesHeader);
  WriteTextFile(report_.csv_path, FormatBopResults(resume.rows, /*header=*/true));
  WriteTextFile(report_.multi_csv_path, FormatBopResults(resume.multi_rows, /*header=*/true, /*with_instance_id=*/true));
  WriteTextFile(side, side_text);
  WriteTextFile(ProgressPath(report_.csv_path),
                resume.up_to ? std::to_string(resume.up_to->first) + " " + std::to_string(resume.up_to->second) + "\n"
                             : std::string());
  std::vector<ImageKey> todo;
  int index = 0;
  for (const auto& [key, unused] : image_targets_) {
    if (index++ % options_.shard_count != options_.shard_index) continue;
    ++report_.images;
    if (resume.Complete(key)) {
      ++report_.images_skipped;
    } else {
      todo.push_back(key);
    }
  }
  if (report_.images_skipped > 0 || resume.dropped > 0) {
    GP_LOG(INFO) << "resuming '" << report_.csv_path << "': " << report_.images_skipped << " image(s) complete, "
                 << resume.dropped << " row(s) of a possibly incomplete image dropped, " << todo.size() << " to do";
  }
  return todo;
}

void BopInferenceRun::PrepareObject(int obj_id) {
  const std::string model_path = dataset_->ModelPath(obj_id, false);
  MeshLoadOptions load;
  load.units = MeshUnits::kMillimetres;  // BOP models are in mm
  ObjectState& state = objects_[obj_id];
  state.estimator = shared_estimator_.get();
  if (use_hooks_ || options_.refining()) state.mesh = std::make_unique<TriangleMesh>(LoadMesh(model_path, load));
  if (use_hooks_) {
    std::shared_ptr<FeatureBackend> backend = hooks_.backend_for_object(obj_id, MeshDiameter(state.mesh->vertices));
    GP_CHECK(backend != nullptr) << "the backend hook returned no backend for object " << obj_id;
    PoseEstimatorOptions estimator_options = options_.estimator;
    estimator_options.onboarding = options_.onboarding;
    object_estimators_[obj_id] = PoseEstimator::Create(estimator_options, backend);
    state.estimator = object_estimators_[obj_id].get();
  }
  if (options_.refining()) {
    state.refiner = std::make_unique<PoseRefiner>(*state.mesh, state.estimator->backend(), options_.refine);
  }
  const std::string banks_dir = options_.banks_dir.empty() ? options_.out_path + ".banks" : options_.banks_dir;
  const std::string bank_path = JoinPaths(banks_dir, "obj_" + BopId(obj_id) + ".bank");
  const std::string backend_id = state.estimator->backend().Id();
  if (FileExists(bank_path)) {
    TemplateBank bank = TemplateBank::Load(bank_path);
    std::string why;
    if (bank.features_id != backend_id) {
      why = "it was made with features '" + bank.features_id + "', not '" + backend_id + "'";
    } else if (bank.level != options_.onboarding.render.level) {
      why = "its template level is " + std::to_string(bank.level) + ", not " +
            std::to_string(options_.onboarding.render.level);
    } else if (bank.inplane_smoothing_deg != options_.onboarding.inplane_smoothing_deg ||
               (bank.inplane_smoothing_deg > 0 &&
                bank.inplane_smoothing_copies != options_.onboarding.inplane_smoothing_copies)) {
      why = "its F_ae in-plane smoothing is " + std::to_string(bank.inplane_smoothing_deg) + " deg x " +
            std::to_string(bank.inplane_smoothing_copies) + ", not " +
            std::to_string(options_.onboarding.inplane_smoothing_deg) + " deg x " +
            std::to_string(options_.onboarding.inplane_smoothing_copies);
    } else if (bank.mesh_hash != HashFile(model_path)) {
      why = "the mesh '" + model_path + "' changed";
    }
    if (why.empty()) {
      state.bank = std::move(bank);
      ++report_.banks_loaded;
      return;
    }
    GP_LOG(INFO) << "re-making the template bank '" << bank_path << "': " << why;
    ++report_.banks_remade;
  }
  const TriangleMesh mesh = state.mesh ? *state.mesh : LoadMesh(model_path, load);
  GP_LOG(INFO) << "onboarding object " << obj_id << " ('" << model_path << "')";
  TemplateBank bank = state.estimator->Onboard(mesh, model_path);
  bank.mesh_units = "mm";
  bank.object_name = "obj_" + BopId(obj_id);
  bank.Save(bank_path, options_.half_features);
  // Use what was saved, so that a resumed run estimates with exactly the same (e.g. float16) features.
  state.bank = TemplateBank::Load(bank_path);
  ++report_.banks_onboarded;
}

void BopInferenceRun::PrepareObjects(const std::vector<ImageKey>& todo) {
  std::set<int> needed;
  for (const ImageKey& key : todo) {
    for (const BopTarget* t : image_targets_[key]) needed.insert(t->obj_id);
  }
  PoseEstimatorOptions estimator_options = options_.estimator;
  estimator_options.weights = options_.weights;
  estimator_options.network = options_.network;
  estimator_options.onboarding = options_.onboarding;
  if (!use_hooks_) shared_estimator_ = PoseEstimator::Create(estimator_options);
  CreateDirs(options_.banks_dir.empty() ? options_.out_path + ".banks" : options_.banks_dir);
  const Timer timer;
  for (int obj_id : needed) PrepareObject(obj_id);
  report_.onboarding_seconds = timer.ElapsedSeconds();
}

// Estimates (and refines) one detection as object obj_id; nothing when it fails or has no hypothesis.
std::optional<Candidate> BopInferenceRun::EstimateDetection(const cv::Mat& rgb, const cv::Mat& depth,
                                                            const CameraIntrinsics& camera,
                                                            const InferenceDetection& d, int obj_id,
                                                            const ImageKey& key, double* ms) {
  ObjectState& object = objects_.at(obj_id);
  Detection detection;
  detection.mask = d.mask;
  detection.box_xywh = d.box_xywh;
  if (hooks_.before_estimate) hooks_.before_estimate(d, obj_id);
  ++report_.estimates;
  const std::string where = "scene " + std::to_string(key.first) + " image " + std::to_string(key.second) + " obj " +
                            std::to_string(obj_id) + " detection entry " + std::to_string(d.index) + ": ";
  Candidate candidate;
  candidate.detection = &d;
  try {
    candidate.report = object.estimator->Estimate(rgb, detection, camera, object.bank);
  } catch (const Error& e) {
    ++report_.estimates_failed;
    Warn(where + e.what(), true);
    return std::nullopt;
  }
  *ms += candidate.report.timings.total_ms;
  if (!candidate.report.success) {
    ++report_.estimates_unsuccessful;
    Warn(where + candidate.report.failure_reason +
             (candidate.report.hypotheses.empty() ? " (not written)" : " (written, low score)"),
         true);
  }
  if (candidate.report.hypotheses.empty()) {
    ++report_.estimates_failed;
    return std::nullopt;
  }
  if (object.refiner) {
    candidate.refined = object.refiner->RefineHypotheses(candidate.report, d.mask, camera, depth);
    *ms += candidate.refined->total_ms;
    report_.refinement_seconds += candidate.refined->total_ms / 1000.0;
    for (const RefinedHypothesis& r : candidate.refined->candidates) {
      report_.refined_hypotheses += r.refinement.refined;
      report_.rejected_refinements += r.rejected;
    }
  }
  return candidate;
}

void BopInferenceRun::ProcessImage(const ImageKey& key) {
  const auto [scene_id, im_id] = key;
  const std::vector<const InferenceDetection*>& dets = image_detections_[key];
  const cv::Mat rgb = dataset_->ReadRgb(scene_id, im_id);
  const cv::Mat depth = options_.use_depth ? dataset_->ReadDepthMm(scene_id, im_id) : cv::Mat();
  const Eigen::Matrix3d& K = dataset_->ImageCamera(scene_id, im_id).K;
  const CameraIntrinsics camera(K(0, 0), K(1, 1), K(0, 2), K(1, 2), rgb.cols, rgb.rows);
  double detection_seconds = 0;
  for (const InferenceDetection* d : dets) {
    if (d->time >= 0) detection_seconds = std::max(detection_seconds, d->time);
    GP_CHECK(d->mask.cols == rgb.cols && d->mask.rows == rgb.rows)
        << "'" << options_.detections_path << "' entry " << d->index << ": mask is " << d->mask.cols << "x"
        << d->mask.rows << " but image '" << dataset_->RgbPath(scene_id, im_id) << "' is " << rgb.cols << "x"
        << rgb.rows;
  }
  double estimation_ms = 0;
  std::vector<BopEstimate> rows, multi_rows;
  std::string side;
  for (const BopTarget* target : image_targets_[key]) {
    std::vector<const InferenceDetection*> chosen;
    for (const InferenceDetection* d : dets) {
      if (d->obj_id == target->obj_id) chosen.push_back(d);
    }
    if (chosen.empty() && !dets.empty()) {
      chosen = dets;  // MegaPose trick: relabel every detection of the image as this object
      ++report_.relabelled_targets;
    }
    std::stable_sort(chosen.begin(), chosen.end(),
                     [](const InferenceDetection* a, const InferenceDetection* b) { return a->score > b->score; });
    if (static_cast<int>(chosen.size()) > max_per_target_) chosen.resize(max_per_target_);
    std::vector<Candidate> candidates;
    for (const InferenceDetection* d : chosen) {
      std::optional<Candidate> c = EstimateDetection(rgb, depth, camera, *d, target->obj_id, key, &estimation_ms);
      if (c) candidates.push_back(std::move(*c));
    }
    std::stable_sort(candidates.begin(), candidates.end(),
                     [](const Candidate& a, const Candidate& b) { return a.score() > b.score(); });
    if (static_cast<int>(candidates.size()) > target->inst_count) candidates.resize(target->inst_count);
    for (size_t instance = 0; instance < candidates.size(); ++instance) {
      const std::vector<WrittenHypothesis> written = WrittenHypotheses(candidates[instance]);
      for (size_t h = 0; h < written.size(); ++h) {
        BopEstimate e;
        e.scene_id = scene_id;
        e.im_id = im_id;
        e.obj_id = target->obj_id;
        e.score = written[h].score;
        e.R = written[h].pose.rotation;
        e.t = written[h].pose.translation;
        e.instance_id = static_cast<int>(instance);
        multi_rows.push_back(e);
        side += HypothesisLine(e, static_cast<int>(h), written[h]);
        if (h == 0) {
          e.instance_id = -1;
          rows.push_back(e);
        }
      }
    }
  }
  const double time = detection_seconds + estimation_ms / 1000.0;
  for (BopEstimate& e : rows) e.time = time;
  for (BopEstimate& e : multi_rows) e.time = time;
  // The image is complete: append its rows (MultiHypothesis and the side file first, so that the main CSV, which
  // decides what is complete on resume, never gets ahead of them).
  AppendText(report_.multi_csv_path, FormatBopResults(multi_rows, /*header=*/false, /*with_instance_id=*/true));
  AppendText(HypothesesPath(report_.csv_path), side);
  AppendText(report_.csv_path, FormatBopResults(rows, /*header=*/false));
  WriteTextFile(ProgressPath(report_.csv_path), std::to_string(scene_id) + " " + std::to_string(im_id) + "\n");
  report_.rows_written += static_cast<int>(rows.size());
  report_.hypothesis_rows_written += static_cast<int>(multi_rows.size());
  report_.estimation_seconds += estimation_ms / 1000.0;
  ++report_.images_processed;
}

BopInferenceReport BopInferenceRun::Run() {
  options_.Check();
  const Timer total_timer;
  report_.csv_path = options_.out_path;
  report_.multi_csv_path = MultiHypothesisPath(options_.out_path);
  GP_CHECK(use_hooks_ || !options_.weights.empty()) << "BopInferenceOptions: weights are required";
  LoadInputs();
  const std::vector<ImageKey> todo = Resume();
  if (!todo.empty()) {
    PrepareObjects(todo);
    ProgressBar bar("bop-infer images", static_cast<int>(todo.size()), options_.show_progress);
    for (const ImageKey& key : todo) {
      if (hooks_.max_new_images >= 0 && report_.images_processed >= hooks_.max_new_images) break;
      ProcessImage(key);
      bar.Tick(1, std::to_string(report_.rows_written) + " rows");
    }
    bar.Finish();
  }
  report_.total_seconds = total_timer.ElapsedSeconds();
  return report_;
}

}  // namespace

void BopInferenceOptions::Check() const {
  GP_CHECK(!dataset_dir.empty()) << "BopInferenceOptions: dataset_dir is required";
  GP_CHECK(!detections_path.empty()) << "BopInferenceOptions: detections_path is required";
  GP_CHECK(!out_path.empty()) << "BopInferenceOptions: out_path is required";
  GP_CHECK(max_detections_per_target >= 0) << "BopInferenceOptions: max_detections_per_target "
                                           << max_detections_per_target << " must be >= 0 (0 = reference)";
  GP_CHECK(shard_count >= 1 && shard_index >= 0 && shard_index < shard_count)
      << "BopInferenceOptions: shard " << shard_index << "/" << shard_count << " is not one of 0.." << shard_count - 1;
  network.Check();
  onboarding.Check();
  if (refining()) refine.Check();
  GP_CHECK(!use_depth || refining()) << "BopInferenceOptions: use_depth needs refinement (refine.iterations > 0 or "
                                        "refine.hypotheses > 1)";
}

std::string MultiHypothesisPath(const std::string& csv_path) {
  const std::string ext = ".csv";
  if (csv_path.size() > ext.size() && csv_path.compare(csv_path.size() - ext.size(), ext.size(), ext) == 0) {
    return csv_path.substr(0, csv_path.size() - ext.size()) + "_MultiHypothesis.csv";
  }
  return csv_path + "_MultiHypothesis.csv";
}

std::string HypothesesPath(const std::string& csv_path) {
  const std::string ext = ".csv";
  if (csv_path.size() > ext.size() && csv_path.compare(csv_path.size() - ext.size(), ext.size(), ext) == 0) {
    return csv_path.substr(0, csv_path.size() - ext.size()) + "_hypotheses.csv";
  }
  return csv_path + "_hypotheses.csv";
}

BopInferenceReport RunBopInference(const BopInferenceOptions& options, const BopInferenceHooks& hooks) {
  return BopInferenceRun(options, hooks).Run();
}

namespace {

// Lines (after the header) of a CSV grouped by image key, in file order per image.
std::map<ImageKey, std::string> LinesByImage(const std::string& path, int shard, std::string* header,
                                             std::map<ImageKey, int>* owner, bool check_owner) {
  GP_CHECK(FileExists(path)) << "shard file '" << path << "' does not exist";
  std::istringstream in(ReadTextFile(path));
  std::string line;
  std::getline(in, line);
  *header = line;
  std::map<ImageKey, std::string> lines;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    int scene_id = 0, im_id = 0;
    GP_CHECK(std::sscanf(line.c_str(), "%d,%d", &scene_id, &im_id) == 2)
        << "'" << path << "': line '" << line << "' does not start with scene_id,im_id";
    const ImageKey key(scene_id, im_id);
    if (check_owner) {
      auto it = owner->find(key);
      GP_CHECK(it == owner->end() || it->second == shard)
          << "image (scene " << scene_id << ", im " << im_id << ") is in two shards (numbers " << it->second
          << " and " << shard << " of the list; the second is '" << path << "')";
      (*owner)[key] = shard;
    }
    lines[key] += line + "\n";
  }
  return lines;
}

}  // namespace

void MergeBopResults(const std::vector<std::string>& shard_csvs, const std::string& out_path) {
  GP_CHECK(!shard_csvs.empty()) << "MergeBopResults: no shard";
  std::map<ImageKey, int> owner;
  for (int part = 0; part < 3; ++part) {
    std::map<ImageKey, std::string> merged;
    std::string header;
    for (size_t shard = 0; shard < shard_csvs.size(); ++shard) {
      const std::string& csv = shard_csvs[shard];
      const std::string path = part == 0 ? csv : part == 1 ? MultiHypothesisPath(csv) : HypothesesPath(csv);
      std::string shard_header;
      for (auto& [key, text] : LinesByImage(path, static_cast<int>(shard), &shard_header, &owner, part == 0)) {
        merged[key] += text;
      }
      GP_CHECK(header.empty() || header == shard_header) << "'" << path << "' has another header than the first shard";
      header = shard_header;
    }
    std::string text = header + "\n";
    for (const auto& [key, lines] : merged) text += lines;
    const std::string out = part == 0 ? out_path : part == 1 ? MultiHypothesisPath(out_path) : HypothesesPath(out_path);
    WriteTextFile(out, text);
  }
  ReadBopResults(out_path);  // the merged CSV must be a valid BOP results file
}

InferenceDetections ReadInferenceDetections(const std::string& path) {
  GP_CHECK(FileExists(path)) << "detections file '" << path << "' does not exist";
  DetectionsReadReport read = ReadDetections(path);
  InferenceDetections out;
  out.warnings = read.warnings;
  for (const BopDetection& d : read.detections) {
    if (!d.has_segmentation || RleArea(d.segmentation) == 0) {
      ++out.empty_masks;
      if (!d.has_segmentation) {
        out.warnings.push_back("'" + path + "' entry " + std::to_string(d.index) + " (scene " +
                               std::to_string(d.scene_id) + ", image " + std::to_string(d.image_id) + ", obj " +
                               std::to_string(d.category_id) + "): no segmentation mask");
      }
      continue;
    }
    InferenceDetection det;
    det.scene_id = d.scene_id;
    det.im_id = d.image_id;
    det.obj_id = d.category_id;
    det.index = d.index;
    det.score = d.score;
    det.time = d.time;
    det.box_xywh = cv::Rect2d(d.bbox[0], d.bbox[1], d.bbox[2], d.bbox[3]);
    det.mask = DecodeRle(d.segmentation);
    out.detections.push_back(std::move(det));
  }
  return out;
}

}  // namespace gigapose
