#include "gigapose/pipeline/bop_inference.h"

#include "gigapose/bop/detections.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <utility>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/bop/results_csv.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/progress_bar.h"
#include "gigapose/util/timer.h"

namespace gigapose {
namespace {

using ImageKey = std::pair<int, int>;  // (scene_id, im_id)

std::string DatasetFolderName(std::string dir) {
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  const size_t slash = dir.find_last_of('/');
  return slash == std::string::npos ? dir : dir.substr(slash + 1);
}

// The complete lines of `path` ("" if the file does not exist); sets `had_partial` if the last line has no newline.
std::string ReadCompleteLines(const std::string& path, bool* had_partial) {
  *had_partial = false;
  if (!FileExists(path)) return "";
  std::string text = ReadTextFile(path);
  if (!text.empty() && text.back() != '\n') {
    *had_partial = true;
    const size_t newline = text.find_last_of('\n');
    text = newline == std::string::npos ? "" : text.substr(0, newline + 1);
  }
  return text;
}

void AppendText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::app | std::ios::binary);
  GP_CHECK(out.good()) << "cannot open '" << path << "' for appending";
  out << text;
  out.flush();
  GP_CHECK(out.good()) << "writing '" << path << "' failed";
}

// "<out>.progress": the last image completed (rows of both CSVs appended and flushed), as "scene_id im_id".
std::string ProgressPath(const std::string& csv_path) { return csv_path + ".progress"; }

std::optional<ImageKey> ReadProgress(const std::string& path) {
  if (!FileExists(path)) return std::nullopt;
  int scene_id = 0, im_id = 0;
  if (std::sscanf(ReadTextFile(path).c_str(), "%d %d", &scene_id, &im_id) != 2) return std::nullopt;
  return ImageKey(scene_id, im_id);
}

// Resume state: rows of the images already complete, kept and rewritten; `complete` tells the images to skip.
struct ResumeState {
  std::vector<BopEstimate> rows, multi_rows;
  std::optional<ImageKey> before;    // images < before are complete
  std::optional<ImageKey> up_to;     // images <= up_to are complete
  int dropped = 0;
  bool Complete(const ImageKey& key) const { return (before && key < *before) || (up_to && key <= *up_to); }
};

// An image is complete if it is before the last image found in the CSV, or if it is at most the image recorded in
// the progress file while the CSV ends with a complete line (the rows are appended before the progress is
// recorded, so a crash in between redoes that image).
ResumeState PrepareResume(const std::string& csv_path, const std::string& multi_path) {
  ResumeState state;
  bool partial = false, multi_partial = false;
  const std::string text = ReadCompleteLines(csv_path, &partial);
  BopResults results, multi;
  if (!text.empty()) results = ParseBopResults(text, csv_path);  // refuses to overwrite what is not a results CSV
  if (!FileExists(csv_path) || !FileExists(multi_path)) {  // start from scratch
    state.dropped = static_cast<int>(results.estimates.size());
    return state;
  }
  const std::string multi_text = ReadCompleteLines(multi_path, &multi_partial);
  if (!multi_text.empty()) multi = ParseBopResults(multi_text, multi_path);
  GP_CHECK(multi.estimates.empty() || multi.has_instance_id)
      << "'" << multi_path << "' exists but is not a MultiHypothesis CSV (no instance_id column)";
  const std::optional<ImageKey> progress = ReadProgress(ProgressPath(csv_path));
  std::optional<ImageKey> last;
  if (!results.estimates.empty()) last = ImageKey(results.estimates.back().scene_id, results.estimates.back().im_id);
  if (last) state.before = *last;
  if (!partial && progress && (!last || *progress >= *last)) state.up_to = *progress;
  for (const BopEstimate& e : results.estimates) {
    if (state.Complete({e.scene_id, e.im_id})) state.rows.push_back(e);
  }
  for (const BopEstimate& e : multi.estimates) {
    if (state.Complete({e.scene_id, e.im_id})) state.multi_rows.push_back(e);
  }
  state.dropped = static_cast<int>(results.estimates.size() - state.rows.size()) + (partial ? 1 : 0);
  return state;
}

struct Candidate {
  const InferenceDetection* detection = nullptr;
  EstimateReport report;
};

}  // namespace

void BopInferenceOptions::Check() const {
  GP_CHECK(!dataset_dir.empty()) << "BopInferenceOptions: dataset_dir is required";
  GP_CHECK(!detections_path.empty()) << "BopInferenceOptions: detections_path is required";
  GP_CHECK(!out_path.empty()) << "BopInferenceOptions: out_path is required";
  GP_CHECK(max_detections_per_target >= 0) << "BopInferenceOptions: max_detections_per_target "
                                           << max_detections_per_target << " must be >= 0 (0 = reference)";
  network.Check();
  onboarding.Check();
}

std::string MultiHypothesisPath(const std::string& csv_path) {
  const std::string ext = ".csv";
  if (csv_path.size() > ext.size() && csv_path.compare(csv_path.size() - ext.size(), ext.size(), ext) == 0) {
    return csv_path.substr(0, csv_path.size() - ext.size()) + "_MultiHypothesis.csv";
  }
  return csv_path + "_MultiHypothesis.csv";
}

BopInferenceReport RunBopInference(const BopInferenceOptions& options, const BopInferenceHooks& hooks) {
  options.Check();
  const Timer total_timer;
  BopInferenceReport report;
  report.csv_path = options.out_path;
  report.multi_csv_path = MultiHypothesisPath(options.out_path);
  const bool use_hooks = static_cast<bool>(hooks.backend_for_object);
  GP_CHECK(use_hooks || !options.weights.empty()) << "BopInferenceOptions: weights are required";

  // Inputs.
  BopDatasetOptions dataset_options;
  dataset_options.split = options.split;
  const BopDataset dataset(options.dataset_dir, dataset_options);
  const std::vector<BopTarget> targets = dataset.ReadTargets(options.targets_path);
  const InferenceDetections read = ReadInferenceDetections(options.detections_path);
  report.targets = static_cast<int>(targets.size());
  report.detections_read = static_cast<int>(read.detections.size());
  report.empty_masks = read.empty_masks;
  if (read.empty_masks > 0) {
    report.warnings.push_back("skipped " + std::to_string(read.empty_masks) + " detection(s) with an empty mask in '" +
                              options.detections_path + "'");
    GP_LOG(WARNING) << report.warnings.back();
  }
  for (const std::string& w : read.warnings) report.warnings.push_back(w);
  // Every object named by a target or a detection needs a model.
  std::set<int> objects;
  for (const BopTarget& t : targets) objects.insert(t.obj_id);
  for (const InferenceDetection& d : read.detections) {
    GP_CHECK(FileExists(dataset.ModelPath(d.obj_id, false)))
        << "'" << options.detections_path << "' entry " << d.index << " names object " << d.obj_id
        << " (scene " << d.scene_id << ", image " << d.im_id << ") which has no model '"
        << dataset.ModelPath(d.obj_id, false) << "'";
  }
  for (int obj_id : objects) {
    GP_CHECK(FileExists(dataset.ModelPath(obj_id, false)))
        << "target object " << obj_id << " has no model '" << dataset.ModelPath(obj_id, false) << "'";
  }
  std::map<ImageKey, std::vector<const InferenceDetection*>> image_detections;
  for (const InferenceDetection& d : read.detections) image_detections[{d.scene_id, d.im_id}].push_back(&d);
  std::map<ImageKey, std::vector<const BopTarget*>> image_targets;  // sorted by (scene, im)
  for (const BopTarget& t : targets) image_targets[{t.scene_id, t.im_id}].push_back(&t);
  report.images = static_cast<int>(image_targets.size());
  const int max_per_target = options.max_detections_per_target > 0
                                 ? options.max_detections_per_target
                                 : (DatasetFolderName(options.dataset_dir) == "icbin" ? 32 : 16);

  // Resume.
  ResumeState resume = PrepareResume(report.csv_path, report.multi_csv_path);
  report.rows_dropped_on_resume = resume.dropped;
  WriteTextFile(report.csv_path, FormatBopResults(resume.rows, /*header=*/true));
  WriteTextFile(report.multi_csv_path, FormatBopResults(resume.multi_rows, /*header=*/true, /*with_instance_id=*/true));
  WriteTextFile(ProgressPath(report.csv_path),
                resume.up_to ? std::to_string(resume.up_to->first) + " " + std::to_string(resume.up_to->second) + "\n"
                             : std::string());
  std::vector<ImageKey> todo;
  for (const auto& [key, unused] : image_targets) {
    if (resume.Complete(key)) {
      ++report.images_skipped;
    } else {
      todo.push_back(key);
    }
  }
  if (report.images_skipped > 0 || resume.dropped > 0) {
    GP_LOG(INFO) << "resuming '" << report.csv_path << "': " << report.images_skipped << " image(s) complete, "
                 << resume.dropped << " row(s) of a possibly incomplete image dropped, " << todo.size() << " to do";
  }
  if (todo.empty()) {
    report.total_seconds = total_timer.ElapsedSeconds();
    return report;
  }

  // Estimators and banks of the objects that still have targets.
  std::set<int> needed;
  for (const ImageKey& key : todo) {
    for (const BopTarget* t : image_targets[key]) needed.insert(t->obj_id);
  }
  PoseEstimatorOptions estimator_options;
  estimator_options.weights = options.weights;
  estimator_options.network = options.network;
  estimator_options.onboarding = options.onboarding;
  std::unique_ptr<PoseEstimator> shared_estimator;
  if (!use_hooks) shared_estimator = PoseEstimator::Create(estimator_options);
  std::map<int, std::unique_ptr<PoseEstimator>> object_estimators;
  std::map<int, TemplateBank> banks;
  const std::string banks_dir = options.banks_dir.empty() ? options.out_path + ".banks" : options.banks_dir;
  CreateDirs(banks_dir);
  const Timer onboarding_timer;
  for (int obj_id : needed) {
    const std::string model_path = dataset.ModelPath(obj_id, false);
    MeshLoadOptions load;
    load.units = MeshUnits::kMillimetres;  // BOP models are in mm
    std::optional<TriangleMesh> mesh;
    PoseEstimator* estimator = shared_estimator.get();
    if (use_hooks) {
      mesh = LoadMesh(model_path, load);
      std::shared_ptr<FeatureBackend> backend = hooks.backend_for_object(obj_id, MeshDiameter(mesh->vertices));
      GP_CHECK(backend != nullptr) << "the backend hook returned no backend for object " << obj_id;
      object_estimators[obj_id] = PoseEstimator::Create(estimator_options, backend);
      estimator = object_estimators[obj_id].get();
    }
    const std::string bank_path = JoinPaths(banks_dir, "obj_" + BopId(obj_id) + ".bank");
    const std::string backend_id = estimator->backend().Id();
    if (FileExists(bank_path)) {
      TemplateBank bank = TemplateBank::Load(bank_path);
      std::string why;
      if (bank.features_id != backend_id) {
        why = "it was made with features '" + bank.features_id + "', not '" + backend_id + "'";
      } else if (bank.level != options.onboarding.render.level) {
        why = "its template level is " + std::to_string(bank.level) + ", not " +
              std::to_string(options.onboarding.render.level);
      } else if (bank.mesh_hash != HashFile(model_path)) {
        why = "the mesh '" + model_path + "' changed";
      }
      if (why.empty()) {
        banks[obj_id] = std::move(bank);
        ++report.banks_loaded;
        continue;
      }
      GP_LOG(INFO) << "re-making the template bank '" << bank_path << "': " << why;
      ++report.banks_remade;
    }
    if (!mesh) mesh = LoadMesh(model_path, load);
    GP_LOG(INFO) << "onboarding object " << obj_id << " ('" << model_path << "')";
    TemplateBank bank = estimator->Onboard(*mesh, model_path);
    bank.mesh_units = "mm";
    bank.object_name = "obj_" + BopId(obj_id);
    bank.Save(bank_path, options.half_features);
    // Use what was saved, so that a resumed run estimates with exactly the same (e.g. float16) features.
    banks[obj_id] = TemplateBank::Load(bank_path);
    ++report.banks_onboarded;
  }
  report.onboarding_seconds = onboarding_timer.ElapsedSeconds();

  // Images.
  ProgressBar bar("bop-infer images", static_cast<int>(todo.size()), options.show_progress);
  int logged_failures = 0;
  for (const ImageKey& key : todo) {
    if (hooks.max_new_images >= 0 && report.images_processed >= hooks.max_new_images) break;
    const auto [scene_id, im_id] = key;
    const std::vector<const InferenceDetection*>& dets = image_detections[key];
    const cv::Mat rgb = dataset.ReadRgb(scene_id, im_id);
    const Eigen::Matrix3d& K = dataset.ImageCamera(scene_id, im_id).K;
    const CameraIntrinsics camera(K(0, 0), K(1, 1), K(0, 2), K(1, 2), rgb.cols, rgb.rows);
    double detection_seconds = 0;
    for (const InferenceDetection* d : dets) {
      if (d->time >= 0) detection_seconds = std::max(detection_seconds, d->time);
      GP_CHECK(d->mask.cols == rgb.cols && d->mask.rows == rgb.rows)
          << "'" << options.detections_path << "' entry " << d->index << ": mask is " << d->mask.cols << "x"
          << d->mask.rows << " but image '" << dataset.RgbPath(scene_id, im_id) << "' is " << rgb.cols << "x"
          << rgb.rows;
    }
    double estimation_ms = 0;
    std::vector<BopEstimate> rows, multi_rows;
    for (const BopTarget* target : image_targets[key]) {
      const int obj_id = target->obj_id;
      std::vector<const InferenceDetection*> chosen;
      for (const InferenceDetection* d : dets) {
        if (d->obj_id == obj_id) chosen.push_back(d);
      }
      if (chosen.empty() && !dets.empty()) {
        chosen = dets;  // MegaPose trick: relabel every detection of the image as this object
        ++report.relabelled_targets;
      }
      std::stable_sort(chosen.begin(), chosen.end(),
                       [](const InferenceDetection* a, const InferenceDetection* b) { return a->score > b->score; });
      if (static_cast<int>(chosen.size()) > max_per_target) chosen.resize(max_per_target);
      PoseEstimator* estimator = use_hooks ? object_estimators.at(obj_id).get() : shared_estimator.get();
      std::vector<Candidate> candidates;
      for (const InferenceDetection* d : chosen) {
        Detection detection;
        detection.mask = d->mask;
        detection.box_xywh = d->box_xywh;
        if (hooks.oracle_query) {
          if (std::optional<OracleQuery> oracle = hooks.oracle_query(*d, obj_id)) {
            detection.xyz = oracle->xyz;
            detection.cam_from_obj = oracle->cam_from_obj;
          }
        }
        ++report.estimates;
        Candidate candidate;
        candidate.detection = d;
        try {
          candidate.report = estimator->Estimate(rgb, detection, camera, banks.at(obj_id));
        } catch (const Error& e) {
          ++report.estimates_failed;
          report.warnings.push_back("scene " + std::to_string(scene_id) + " image " + std::to_string(im_id) +
                                    " obj " + std::to_string(obj_id) + " detection entry " +
                                    std::to_string(d->index) + ": " + e.what());
          if (logged_failures++ < 10) {
            GP_LOG(WARNING) << report.warnings.back();
          }
          continue;
        }
        estimation_ms += candidate.report.timings.total_ms;
        if (!candidate.report.success) {
          ++report.estimates_unsuccessful;
          report.warnings.push_back("scene " + std::to_string(scene_id) + " image " + std::to_string(im_id) +
                                    " obj " + std::to_string(obj_id) + " detection entry " +
                                    std::to_string(d->index) + ": " + candidate.report.failure_reason +
                                    (candidate.report.hypotheses.empty() ? " (not written)" : " (written, low score)"));
          if (logged_failures++ < 10) {
            GP_LOG(WARNING) << report.warnings.back();
          }
        }
        if (candidate.report.hypotheses.empty()) {
          ++report.estimates_failed;
          continue;
        }
        candidates.push_back(std::move(candidate));
      }
      std::stable_sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
        return a.report.hypotheses[0].score > b.report.hypotheses[0].score;
      });
      if (static_cast<int>(candidates.size()) > target->inst_count) candidates.resize(target->inst_count);
      for (size_t instance = 0; instance < candidates.size(); ++instance) {
        const std::vector<PoseHypothesis>& hypotheses = candidates[instance].report.hypotheses;
        for (size_t h = 0; h < hypotheses.size(); ++h) {
          BopEstimate e;
          e.scene_id = scene_id;
          e.im_id = im_id;
          e.obj_id = obj_id;
          e.score = hypotheses[h].score;
          e.R = hypotheses[h].cam_from_obj.rotation;
          e.t = hypotheses[h].cam_from_obj.translation;
          e.instance_id = static_cast<int>(instance);
          multi_rows.push_back(e);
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
    // The image is complete: append its rows (MultiHypothesis first, so that the main CSV, which decides what is
    // complete on resume, never gets ahead of it).
    AppendText(report.multi_csv_path, FormatBopResults(multi_rows, /*header=*/false, /*with_instance_id=*/true));
    AppendText(report.csv_path, FormatBopResults(rows, /*header=*/false));
    WriteTextFile(ProgressPath(report.csv_path), std::to_string(scene_id) + " " + std::to_string(im_id) + "\n");
    report.rows_written += static_cast<int>(rows.size());
    report.hypothesis_rows_written += static_cast<int>(multi_rows.size());
    report.estimation_seconds += estimation_ms / 1000.0;
    ++report.images_processed;
    bar.Tick(1, std::to_string(report.rows_written) + " rows");
  }
  bar.Finish();
  report.total_seconds = total_timer.ElapsedSeconds();
  return report;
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
