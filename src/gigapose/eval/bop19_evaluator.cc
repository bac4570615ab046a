#include "gigapose/eval/bop19_evaluator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <set>
#include <sstream>
#include <tuple>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/timer.h"

namespace gigapose {
namespace {

using ImageKey = std::pair<int, int>;  // (scene_id, im_id)

// Per target image: obj_id -> inst_count.
std::map<ImageKey, std::map<int, int>> GroupTargets(const std::vector<BopTarget>& targets) {
  std::map<ImageKey, std::map<int, int>> out;
  for (const BopTarget& t : targets) {
    auto& objs = out[{t.scene_id, t.im_id}];
    GP_CHECK(!objs.count(t.obj_id)) << "duplicate target: scene " << t.scene_id << " image " << t.im_id << " obj "
                                    << t.obj_id;
    objs[t.obj_id] = t.inst_count;
  }
  return out;
}

// visib_gt_min = -1: per image, the inst_count most visible GTs of every target object are valid.
std::vector<bool> ValidGts(const std::vector<BopGtInstance>& gts, const std::vector<BopGtInfo>& infos,
                           const std::map<int, int>& im_targets, int scene_id, int im_id) {
  GP_CHECK(gts.size() == infos.size()) << "scene " << scene_id << " image " << im_id << ": scene_gt has "
                                       << gts.size() << " instances but scene_gt_info has " << infos.size();
  std::vector<int> order(gts.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return infos[a].visib_fract > infos[b].visib_fract; });
  std::map<int, int> to_add = im_targets;
  std::vector<bool> valid(gts.size(), false);
  for (int gt_id : order) {
    auto it = to_add.find(gts[gt_id].obj_id);
    if (it != to_add.end() && it->second > 0) {
      valid[gt_id] = true;
      --it->second;
    }
  }
  return valid;
}

}  // namespace

const char* BopErrorTypeName(BopErrorType type) {
  switch (type) {
    case BopErrorType::kVsd: return "vsd";
    case BopErrorType::kMssd: return "mssd";
    case BopErrorType::kMspd: return "mspd";
  }
  return "?";
}

std::vector<BopErrorType> ParseBopErrorTypes(const std::string& text) {
  std::vector<BopErrorType> types;
  std::stringstream in(text);
  std::string name;
  while (std::getline(in, name, ',')) {
    if (name.empty()) continue;
    BopErrorType type;
    if (name == "vsd") type = BopErrorType::kVsd;
    else if (name == "mssd") type = BopErrorType::kMssd;
    else if (name == "mspd") type = BopErrorType::kMspd;
    else GP_THROW() << "unknown BOP error type '" << name << "' in '" << text << "' (expected vsd, mssd, mspd)";
    if (std::find(types.begin(), types.end(), type) == types.end()) types.push_back(type);
  }
  GP_CHECK(!types.empty()) << "no BOP error type given in '" << text << "'";
  return types;
}

void Bop19Options::Check() const {
  GP_CHECK(!error_types.empty()) << "Bop19Options: no error type";
  GP_CHECK(max_sym_disc_step > 0) << "Bop19Options: max_sym_disc_step must be positive, got " << max_sym_disc_step;
  vsd.Check();
  GP_CHECK(!vsd_thresholds.empty() && !mssd_thresholds.empty() && !mspd_thresholds.empty())
      << "Bop19Options: empty threshold list";
  GP_CHECK(image_width >= 0) << "Bop19Options: image_width must be >= 0, got " << image_width;
}

MetricScores ScoreErrors(const BopDataset& dataset, const std::vector<BopTarget>& targets,
                         const std::vector<EstimateErrors>& errors, BopErrorType type,
                         const std::vector<double>& thresholds, const std::vector<int>& error_index,
                         const std::function<double(int, double)>& normalise, bool keep_matches) {
  GP_CHECK(thresholds.size() == error_index.size()) << "ScoreErrors: thresholds and error_index differ in size";
  MetricScores scores;
  scores.type = type;
  scores.thresholds = thresholds;
  scores.tp_counts.assign(thresholds.size(), 0);
  const auto grouped = GroupTargets(targets);
  // Errors per image, in evaluation order; matching sorts them stably by score.
  std::map<ImageKey, std::vector<const EstimateErrors*>> per_image;
  for (const EstimateErrors& e : errors) per_image[{e.scene_id, e.im_id}].push_back(&e);
  for (auto& [key, list] : per_image)
    std::stable_sort(list.begin(), list.end(),
                     [](const EstimateErrors* a, const EstimateErrors* b) { return a->score > b->score; });
  std::map<int, std::vector<int>> obj_tp;
  if (keep_matches) scores.matches.resize(thresholds.size());
  for (const auto& [key, im_targets] : grouped) {
    const auto [scene_id, im_id] = key;
    const std::vector<BopGtInstance>& gts = dataset.ImageGt(scene_id, im_id);
    const std::vector<BopGtInfo>& infos = dataset.ImageGtInfo(scene_id, im_id);
    const std::vector<bool> valid = ValidGts(gts, infos, im_targets, scene_id, im_id);
    for (size_t g = 0; g < gts.size(); ++g) {
      if (!valid[g]) continue;
      ++scores.targets_count;
      ++scores.obj_targets[gts[g].obj_id];
      obj_tp[gts[g].obj_id].resize(thresholds.size(), 0);
    }
    static const std::vector<const EstimateErrors*> kNone;
    auto it = per_image.find(key);
    const std::vector<const EstimateErrors*>& ests = it == per_image.end() ? kNone : it->second;
    for (size_t k = 0; k < thresholds.size(); ++k) {
      std::vector<int> matched_est(gts.size(), -1);
      std::vector<const EstimateErrors*> matched_ptr(gts.size(), nullptr);
      std::vector<double> matched_error(gts.size(), -1);
      for (const EstimateErrors* e : ests) {
        int best_gt = -1;
        double best_error = thresholds[k];
        for (const auto& [gt_id, values] : e->errors) {
          if (gt_id < 0 || gt_id >= static_cast<int>(gts.size()) || !valid[gt_id] || matched_est[gt_id] != -1) continue;
          const double v = normalise(e->obj_id, values.at(error_index[k]));
          if (v < best_error) {
            best_error = v;
            best_gt = gt_id;
          }
        }
        if (best_gt >= 0) {
          matched_est[best_gt] = e->est_id;
          matched_ptr[best_gt] = e;
          matched_error[best_gt] = best_error;
        }
      }
      for (size_t g = 0; g < gts.size(); ++g) {
        if (!im_targets.count(gts[g].obj_id)) continue;  // GTs of non-target objects are not listed
        if (valid[g] && matched_est[g] != -1) {
          ++scores.tp_counts[k];
          ++obj_tp[gts[g].obj_id][k];
        }
        if (keep_matches) {
          GtMatch m;
          m.scene_id = scene_id;
          m.im_id = im_id;
          m.obj_id = gts[g].obj_id;
          m.gt_id = static_cast<int>(g);
          m.est_id = matched_est[g];
          m.score = matched_ptr[g] ? matched_ptr[g]->score : -1;
          m.error = matched_error[g];
          m.valid = valid[g];
          m.visib_fract = infos[g].visib_fract;
          scores.matches[k].push_back(m);
        }
      }
    }
  }
  for (size_t k = 0; k < thresholds.size(); ++k)
    scores.recalls.push_back(scores.targets_count > 0 ? scores.tp_counts[k] / static_cast<double>(scores.targets_count)
                                                      : 0.0);
  for (const auto& [obj_id, tps] : obj_tp) {
    std::vector<double>& r = scores.obj_recalls[obj_id];
    for (size_t k = 0; k < thresholds.size(); ++k) r.push_back(tps[k] / static_cast<double>(scores.obj_targets[obj_id]));
  }
  double sum = 0;
  for (double r : scores.recalls) sum += r;
  scores.ar = scores.recalls.empty() ? 0.0 : sum / scores.recalls.size();
  return scores;
}

namespace {

// The rows that are not evaluated, counted by reason in the report, and one line each (sorted by CSV line).
struct IgnoredRows {
  Bop19Report* report;
  std::vector<std::pair<int, std::string>> issues;  // (CSV line, text)
  void Ignore(const BopEstimate& e, const std::string& reason) {
    ++report->rows_ignored[reason];
    std::ostringstream s;
    s << "line " << e.line << " (scene " << e.scene_id << ", image " << e.im_id << ", obj " << e.obj_id
      << ", score " << e.score << "): " << reason;
    issues.emplace_back(e.line, s.str());
  }
};

// Average time per image over every image of the CSV (bop_toolkit: -1 if any time is negative).
double AverageTimePerImage(const std::vector<BopEstimate>& estimates) {
  std::map<ImageKey, double> times;
  for (const BopEstimate& e : estimates) {
    if (e.time < 0) return -1;
    times.emplace(ImageKey{e.scene_id, e.im_id}, e.time);
  }
  if (times.empty()) return -1;
  double sum = 0;
  for (const auto& [k, t] : times) sum += t;
  return sum / times.size();
}

// Estimates per image and object, in file order (est_id = index in that list); the rows outside the dataset or
// its targets are ignored with their reason.
std::map<ImageKey, std::map<int, std::vector<int>>> GroupEstimates(
    const BopDataset& dataset, const std::vector<BopEstimate>& estimates,
    const std::map<ImageKey, std::map<int, int>>& grouped_targets, const std::map<int, ModelInfo>& models_info,
    IgnoredRows* ignored) {
  std::map<ImageKey, std::map<int, std::vector<int>>> grouped;
  std::set<int> scene_ids;
  for (int s : dataset.SceneIds()) scene_ids.insert(s);
  for (size_t i = 0; i < estimates.size(); ++i) {
    const BopEstimate& e = estimates[i];
    if (!scene_ids.count(e.scene_id)) {
      ignored->Ignore(e, "scene not in the dataset");
      continue;
    }
    if (!dataset.SceneGt(e.scene_id).count(e.im_id)) {
      ignored->Ignore(e, "image not in the dataset");
      continue;
    }
    grouped[{e.scene_id, e.im_id}][e.obj_id].push_back(static_cast<int>(i));
  }
  for (const auto& [key, objs] : grouped) {
    auto t = grouped_targets.find(key);
    for (const auto& [obj_id, list] : objs) {
      for (int i : list) {
        const BopEstimate& e = estimates[i];
        if (!models_info.count(obj_id)) ignored->Ignore(e, "object not in the dataset (models_info.json)");
        else if (t == grouped_targets.end()) ignored->Ignore(e, "image not a target");
        else if (!t->second.count(obj_id)) ignored->Ignore(e, "object not a target of its image");
      }
    }
  }
  return grouped;
}

// The identity of one evaluated estimate, its errors still empty.
EstimateErrors ErrorsOf(const BopEstimate& e, int scene_id, int im_id, int obj_id, int est_id) {
  EstimateErrors out;
  out.scene_id = scene_id;
  out.im_id = im_id;
  out.obj_id = obj_id;
  out.est_id = est_id;
  out.score = e.score;
  out.line = e.line;
  return out;
}

// VSD of one estimate against one GT of an image: the test depth's distance map (read once per image) and the
// GT renders' distance maps (once per GT) are cached in `image`.
struct VsdImage {
  cv::Mat depth_test, dist_test;
  std::map<int, cv::Mat> gt_dist;  // gt_id -> distance map of the GT render
};

std::vector<double> VsdErrors(const BopDataset& dataset, int scene_id, int im_id, const BopImageCamera& camera,
                              const DepthRenderer& renderer, int obj_id, double diameter, const BopEstimate& e,
                              const BopGtInstance& gt, int gid, const Bop19Options& options, VsdImage* image) {
  if (!OverlappingSphereProjections(0.5 * diameter, e.t, gt.t)) return std::vector<double>(options.vsd.taus.size(), 1.0);
  if (image->depth_test.empty()) {
    image->depth_test = dataset.ReadDepthMm(scene_id, im_id);
    image->dist_test = DepthToDistance(image->depth_test, camera.K);
  }
  const cv::Mat& depth_test = image->depth_test;
  auto render = [&](const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
    const cv::Mat depth = renderer(obj_id, R, t, camera.K, depth_test.cols, depth_test.rows);
    GP_CHECK(depth.type() == CV_32F && depth.size() == depth_test.size())
        << "depth renderer returned a " << depth.cols << "x" << depth.rows << " map of type " << depth.type()
        << ", expected CV_32F " << depth_test.cols << "x" << depth_test.rows;
    return DepthToDistance(depth, camera.K);
  };
  auto d = image->gt_dist.find(gid);
  if (d == image->gt_dist.end()) d = image->gt_dist.emplace(gid, render(gt.R, gt.t)).first;
  return VsdFromDistances(image->dist_test, render(e.R, e.t), d->second, diameter, options.vsd).errors;
}

// The scores of one error type from its errors (MSSD / diameter, MSPD x 640 / width, VSD per tau x threshold).
MetricScores ScoreMetric(BopErrorType type, const BopDataset& dataset, const std::vector<BopTarget>& targets,
                         std::vector<EstimateErrors> errors, const std::map<int, ModelInfo>& models_info, int width,
                         const Bop19Options& options) {
  MetricScores scores;
  if (type == BopErrorType::kMssd) {
    scores = ScoreErrors(dataset, targets, errors, type, options.mssd_thresholds,
                         std::vector<int>(options.mssd_thresholds.size(), 0),
                         [&](int obj_id, double raw) { return raw / models_info.at(obj_id).diameter; },
                         options.keep_matches);
  } else if (type == BopErrorType::kMspd) {
    const double factor = 640.0 / static_cast<double>(width);
    scores = ScoreErrors(dataset, targets, errors, type, options.mspd_thresholds,
                         std::vector<int>(options.mspd_thresholds.size(), 0),
                         [factor](int, double raw) { return factor * raw; }, options.keep_matches);
  } else {
    std::vector<double> thresholds, taus;
    std::vector<int> index;
    for (size_t i = 0; i < options.vsd.taus.size(); ++i) {
      for (double theta : options.vsd_thresholds) {
        thresholds.push_back(theta);
        taus.push_back(options.vsd.taus[i]);
        index.push_back(static_cast<int>(i));
      }
    }
    scores = ScoreErrors(dataset, targets, errors, type, thresholds, index, [](int, double raw) { return raw; },
                         options.keep_matches);
    scores.taus = taus;
  }
  scores.errors = std::move(errors);
  return scores;
}

}  // namespace

Bop19Report EvaluateBop19(const BopDataset& dataset, const std::vector<BopTarget>& targets,
                          const std::vector<BopEstimate>& estimates, const std::map<int, ModelInfo>& models_info,
                          const ModelPointsProvider& points, const DepthRenderer& renderer,
                          const Bop19Options& options) {
  options.Check();
  const bool want_vsd = std::count(options.error_types.begin(), options.error_types.end(), BopErrorType::kVsd) > 0;
  const bool want_mssd = std::count(options.error_types.begin(), options.error_types.end(), BopErrorType::kMssd) > 0;
  const bool want_mspd = std::count(options.error_types.begin(), options.error_types.end(), BopErrorType::kMspd) > 0;
  GP_CHECK(!want_vsd || renderer) << "VSD needs a depth renderer";
  Bop19Report report;
  report.rows_total = static_cast<int>(estimates.size());
  report.targets = static_cast<int>(targets.size());
  IgnoredRows ignored{&report, {}};

  report.average_time_per_image = AverageTimePerImage(estimates);
  const auto grouped_targets = GroupTargets(targets);
  const auto grouped = GroupEstimates(dataset, estimates, grouped_targets, models_info, &ignored);

  // Symmetries, points and diameters of the target objects.
  std::map<int, std::vector<SymmetryTransform>> syms;
  std::map<int, Eigen::Matrix3Xd> pts;
  auto object_data = [&](int obj_id) {
    if (!syms.count(obj_id)) {
      syms[obj_id] = GetSymmetryTransformations(models_info.at(obj_id), options.max_sym_disc_step);
      pts[obj_id] = points(obj_id);
      GP_CHECK(pts[obj_id].cols() > 0) << "object " << obj_id << ": empty evaluation point set";
    }
  };
  int width = options.image_width;
  if (want_mspd && width == 0) width = dataset.CameraInfo().width;

  std::vector<EstimateErrors> errors_mssd, errors_mspd, errors_vsd;
  Timer timer;
  for (const auto& [key, im_targets] : grouped_targets) {
    auto g = grouped.find(key);
    if (g == grouped.end()) continue;
    const auto [scene_id, im_id] = key;
    const std::vector<BopGtInstance>& gts = dataset.ImageGt(scene_id, im_id);
    const BopImageCamera& camera = dataset.ImageCamera(scene_id, im_id);
    VsdImage vsd_image;
    for (const auto& [obj_id, list] : g->second) {
      auto t = im_targets.find(obj_id);
      if (t == im_targets.end() || !models_info.count(obj_id)) continue;
      object_data(obj_id);
      const double diameter = models_info.at(obj_id).diameter;
      std::vector<int> est_ids(list.size());
      std::iota(est_ids.begin(), est_ids.end(), 0);
      std::stable_sort(est_ids.begin(), est_ids.end(),
                       [&](int a, int b) { return estimates[list[a]].score > estimates[list[b]].score; });
      const size_t n_top = std::min<size_t>(est_ids.size(), static_cast<size_t>(std::max(0, t->second)));
      for (size_t r = n_top; r < est_ids.size(); ++r) {
        ignored.Ignore(estimates[list[est_ids[r]]], "ranked below inst_count");
      }
      for (size_t r = 0; r < n_top; ++r) {
        const BopEstimate& e = estimates[list[est_ids[r]]];
        ++report.rows_evaluated;
        const EstimateErrors base = ErrorsOf(e, scene_id, im_id, obj_id, est_ids[r]);
        EstimateErrors mssd = base, mspd = base, vsd = base;
        for (size_t gt_id = 0; gt_id < gts.size(); ++gt_id) {
          const BopGtInstance& gt = gts[gt_id];
          if (gt.obj_id != obj_id) continue;
          const int gid = static_cast<int>(gt_id);
          if (want_mssd) {
            mssd.errors[gid] = {SpheresOverlap(e.t, gt.t, diameter)
                                    ? Mssd(e.R, e.t, gt.R, gt.t, pts[obj_id], syms[obj_id])
                                    : std::numeric_limits<double>::infinity()};
          }
          if (want_mspd) mspd.errors[gid] = {Mspd(e.R, e.t, gt.R, gt.t, camera.K, pts[obj_id], syms[obj_id])};
          if (want_vsd) {
            vsd.errors[gid] = VsdErrors(dataset, scene_id, im_id, camera, renderer, obj_id, diameter, e, gt, gid,
                                        options, &vsd_image);
          }
        }
        if (want_mssd) errors_mssd.push_back(std::move(mssd));
        if (want_mspd) errors_mspd.push_back(std::move(mspd));
        if (want_vsd) errors_vsd.push_back(std::move(vsd));
      }
    }
  }
  std::vector<std::pair<int, std::string>>& issues = ignored.issues;
  std::stable_sort(issues.begin(), issues.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (size_t i = 0; i < issues.size() && i < 1000; ++i) report.issues.push_back(issues[i].second);
  report.seconds_errors = timer.ElapsedSeconds();
  timer.Restart();

  double ar_sum = 0;
  for (BopErrorType type : options.error_types) {
    std::vector<EstimateErrors>& errors =
        type == BopErrorType::kMssd ? errors_mssd : type == BopErrorType::kMspd ? errors_mspd : errors_vsd;
    MetricScores scores = ScoreMetric(type, dataset, targets, std::move(errors), models_info, width, options);
    ar_sum += scores.ar;
    report.metrics[type] = std::move(scores);
  }
  report.ar = ar_sum / options.error_types.size();
  report.seconds_scoring = timer.ElapsedSeconds();
  return report;
}

}  // namespace gigapose
