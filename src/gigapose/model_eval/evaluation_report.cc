// Aggregation, factor bins, JSON / Markdown / CSV and plots of the held-out evaluation (model_evaluation.h).
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <random>
#include <sstream>

#include "gigapose/eval/pose_error.h"
#include "gigapose/image/image_io.h"
#include "gigapose/model_eval/model_evaluation.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/statistics.h"
#include "gigapose/visualization/line_plot.h"

namespace gigapose {
namespace {

constexpr double kViewThresholdDeg = 20.0;

std::string Fixed(double v, int digits) {
  if (!std::isfinite(v)) return "-";
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

nlohmann::json ConditionJson(const ConditionMetrics& m) {
  return {{"distribution", m.distribution},
          {"condition", m.condition},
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

nlohmann::json BinJson(const FactorBin& b) {
  return {{"factor", b.factor}, {"label", b.label}, {"lo", b.lo}, {"hi", b.hi}, {"num_queries", b.num_queries},
          {"top1_accuracy_20deg", b.top1_accuracy}, {"top5_accuracy_20deg", b.top5_accuracy},
          {"ar_mssd", b.ar_mssd}, {"ar_mspd", b.ar_mspd}};
}

FactorBin MakeBin(const std::string& factor, const std::string& label, double lo, double hi,
                  const std::vector<EvaluatedQuery>& rows) {
  FactorBin bin;
  bin.factor = factor;
  bin.label = label;
  bin.lo = lo;
  bin.hi = hi;
  bin.num_queries = static_cast<int>(rows.size());
  if (rows.empty()) return bin;
  const ConditionMetrics m = AggregateQueries("", "", 1.0, rows);
  bin.top1_accuracy = m.top1_accuracy;
  bin.top5_accuracy = m.top5_accuracy;
  bin.ar_mssd = m.ar_mssd;
  bin.ar_mspd = m.ar_mspd;
  return bin;
}

void WritePlots(const ModelEvaluationReport& report, const std::string& dir) {
  // In-plane sweep: top-1 and AR_MSPD against the rendered in-plane angle.
  std::vector<PlotSeries> top1, ar;
  for (const auto& [set, bins] : report.inplane_sweep) {
    PlotSeries t{set + " top-1 < 20 deg", {}, {}, true}, a{set + " AR_MSPD", {}, {}, true};
    for (const FactorBin& b : bins) {
      t.x.push_back(b.lo);
      t.y.push_back(100 * b.top1_accuracy);
      a.x.push_back(b.lo);
      a.y.push_back(b.ar_mspd);
    }
    top1.push_back(t);
    ar.push_back(a);
  }
  LinePlotOptions a;
  a.title = "retrieval vs the query's in-plane angle (same views rotated)";
  a.x_label = "in-plane angle about the ray to the nearest template (deg)";
  a.y_label = "top-1 accuracy (%)";
  a.y_min = 0;
  a.y_max = 100;
  LinePlotOptions b = a;
  b.title = "pose recall vs the query's in-plane angle";
  b.y_label = "AR_MSPD";
  b.y_max = 1;
  if (!top1.empty()) {
    WriteImageRgb(JoinPaths(dir, "inplane.png"), StackPanels({DrawLinePlot(top1, a), DrawLinePlot(ar, b)}, 2));
  }
  // Robustness to the mask: uniform-rotation rows against the mean IoU of each condition.
  std::vector<PlotSeries> accuracy, recall;
  for (const auto& [set, conditions] : report.sets) {
    PlotSeries t{set + " top-1 retrieval < 20 deg", {}, {}, true}, m{set + " AR_MSSD", {}, {}, true},
        p{set + " AR_MSPD", {}, {}, true};
    for (const ConditionMetrics& c : conditions) {
      if (c.distribution != "uniform") continue;
      t.x.push_back(c.mean_iou);
      t.y.push_back(100 * c.top1_accuracy);
      m.x.push_back(c.mean_iou);
      m.y.push_back(c.ar_mssd);
      p.x.push_back(c.mean_iou);
      p.y.push_back(c.ar_mspd);
    }
    accuracy.push_back(t);
    recall.push_back(m);
    recall.push_back(p);
  }
  LinePlotOptions c = a;
  c.title = "retrieval accuracy vs mask IoU (uniform rotations)";
  c.x_label = "mask IoU with the GT visible mask";
  LinePlotOptions d = c;
  d.title = "pose recall vs mask IoU (uniform rotations)";
  d.y_label = "AR";
  d.y_max = 1;
  WriteImageRgb(JoinPaths(dir, "mask_iou.png"), StackPanels({DrawLinePlot(accuracy, c), DrawLinePlot(recall, d)}, 2));
}

}  // namespace

ConditionMetrics AggregateQueries(const std::string& distribution, const std::string& condition, double target_iou,
                                  const std::vector<EvaluatedQuery>& rows) {
  ConditionMetrics m;
  m.distribution = distribution;
  m.condition = condition;
  m.target_iou = target_iou;
  m.num_queries = static_cast<int>(rows.size());
  const std::vector<double> mssd_th = BopArange(0.05, 0.51, 0.05), mspd_th = BopArange(5, 51, 5);
  m.mssd_recall.assign(mssd_th.size(), 0);
  m.mspd_recall.assign(mspd_th.size(), 0);
  std::vector<double> view, inplane, scale, mssd, mspd;
  double iou_sum = 0;
  for (const EvaluatedQuery& r : rows) {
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

std::vector<FactorBin> FactorBins(const std::vector<EvaluatedQuery>& rows) {
  struct Factor {
    const char* name;
    double (*value)(const EvaluatedQuery&);
    std::vector<double> edges;
  };
  const std::vector<Factor> factors = {
      {"inplane_deg", [](const EvaluatedQuery& r) { return r.inplane_deg; }, {0, 15, 30, 60, 90, 135, 180.001}},
      {"off_axis_deg", [](const EvaluatedQuery& r) { return r.off_axis_deg; }, {0, 5, 10, 15, 90}},
      {"size_px", [](const EvaluatedQuery& r) { return r.size_px; }, {0, 120, 160, 200, 1e9}},
      {"visible_fraction", [](const EvaluatedQuery& r) { return r.visible_fraction; }, {0, 0.5, 0.8, 0.95, 1.001}},
      {"occluders", [](const EvaluatedQuery& r) { return static_cast<double>(r.num_occluders); }, {0, 1, 2, 3}},
      {"flat_light", [](const EvaluatedQuery& r) { return r.flat_light ? 1.0 : 0.0; }, {0, 1, 2}},
  };
  std::vector<FactorBin> bins;
  for (const Factor& f : factors) {
    for (size_t k = 0; k + 1 < f.edges.size(); ++k) {
      std::vector<EvaluatedQuery> in;
      for (const EvaluatedQuery& r : rows) {
        const double v = f.value(r);
        if (r.condition == "gt" && r.distribution != "sweep" && v >= f.edges[k] && v < f.edges[k + 1]) in.push_back(r);
      }
      std::string label = Fixed(f.edges[k], f.edges[k] < 1.5 && f.edges[k + 1] <= 1.01 ? 2 : 0) + "-" +
                          (f.edges[k + 1] >= 1e8 ? std::string("") : Fixed(f.edges[k + 1], f.edges[k + 1] <= 1.01 ? 2 : 0));
      if (std::string(f.name) == "occluders") label = std::to_string(static_cast<int>(f.edges[k]));
      if (std::string(f.name) == "flat_light") label = k == 0 ? "shaded" : "flat";
      bins.push_back(MakeBin(f.name, label, f.edges[k], f.edges[k + 1], in));
    }
  }
  return bins;
}

std::vector<FactorBin> SweepBins(const std::vector<EvaluatedQuery>& rows, const std::vector<double>& angles_deg) {
  std::vector<FactorBin> bins;
  for (double angle : angles_deg) {
    std::vector<EvaluatedQuery> in;
    for (const EvaluatedQuery& r : rows) {
      if (r.distribution == "sweep" && std::abs(r.sweep_angle_deg - angle) < 1e-9) in.push_back(r);
    }
    if (!in.empty()) bins.push_back(MakeBin("inplane_sweep_deg", Fixed(angle, 1), angle, angle, in));
  }
  return bins;
}

namespace {

// Max - min over the angles of the share of views that succeed at each angle, in percentage points;
// outcomes[v][a] = view v succeeded at angle a.
double RangePoints(const std::vector<std::vector<char>>& outcomes) {
  const size_t num_angles = outcomes.front().size();
  double lo = 1e9, hi = -1e9;
  for (size_t a = 0; a < num_angles; ++a) {
    int hits = 0;
    for (const std::vector<char>& view : outcomes) hits += view[a];
    const double share = 100.0 * hits / outcomes.size();
    lo = std::min(lo, share), hi = std::max(hi, share);
  }
  return hi - lo;
}

// The q-quantile (0..1) of `values` by the nearest rank.
double Quantile(std::vector<double> values, double q) {
  std::sort(values.begin(), values.end());
  const size_t k = std::min(values.size() - 1, static_cast<size_t>(std::floor(q * (values.size() - 1) + 0.5)));
  return values[k];
}

}  // namespace

SweepFlatness MeasureSweepFlatness(const std::vector<EvaluatedQuery>& rows, const std::vector<double>& angles_deg,
                                   int resamples, uint64_t seed) {
  GP_CHECK(resamples > 0) << "resamples must be > 0, got " << resamples;
  // view (object, query) -> success per angle (-1 = not rendered at that angle).
  std::map<std::pair<std::string, int>, std::vector<int>> by_view;
  for (const EvaluatedQuery& r : rows) {
    if (r.distribution != "sweep") continue;
    for (size_t a = 0; a < angles_deg.size(); ++a) {
      if (std::abs(r.sweep_angle_deg - angles_deg[a]) > 1e-9) continue;
      std::vector<int>& view = by_view[{r.object, r.query}];
      view.resize(angles_deg.size(), -1);
      view[a] = r.top1_view_err < kViewThresholdDeg;
    }
  }
  std::vector<std::vector<char>> outcomes;
  for (const auto& [key, view] : by_view) {
    if (std::count(view.begin(), view.end(), -1) == 0) outcomes.emplace_back(view.begin(), view.end());
  }
  SweepFlatness f;
  f.views = static_cast<int>(outcomes.size());
  if (outcomes.empty() || angles_deg.empty()) return f;
  f.range_points = RangePoints(outcomes);
  std::mt19937_64 rng(seed);
  std::vector<double> flat, boot;
  std::vector<std::vector<char>> draw(outcomes.size());
  for (int k = 0; k < resamples; ++k) {
    for (size_t v = 0; v < outcomes.size(); ++v) {
      draw[v] = outcomes[v];
      std::shuffle(draw[v].begin(), draw[v].end(), rng);
    }
    flat.push_back(RangePoints(draw));
    std::uniform_int_distribution<size_t> pick(0, outcomes.size() - 1);
    for (size_t v = 0; v < outcomes.size(); ++v) draw[v] = outcomes[pick(rng)];
    boot.push_back(RangePoints(draw));
  }
  f.flat_median_points = Quantile(flat, 0.5);
  f.flat_p95_points = Quantile(flat, 0.95);
  f.ci_lo_points = Quantile(boot, 0.05);
  f.ci_hi_points = Quantile(boot, 0.95);
  return f;
}

nlohmann::json ModelEvaluationReport::ToJson() const {
  nlohmann::json j;
  for (const auto& [set, conditions] : sets) {
    for (const ConditionMetrics& m : conditions) j["sets"][set].push_back(ConditionJson(m));
  }
  for (const auto& [set, bins] : inplane_sweep) {
    for (const FactorBin& b : bins) j["inplane_sweep"][set].push_back(BinJson(b));
    const SweepFlatness& f = inplane_sweep_flatness.at(set);
    j["inplane_sweep_range_points"][set] = f.range_points;
    j["inplane_sweep_flatness"][set] = {{"views", f.views},
                                        {"range_points", f.range_points},
                                        {"flat_median_points", f.flat_median_points},
                                        {"flat_p95_points", f.flat_p95_points},
                                        {"ci_lo_points", f.ci_lo_points},
                                        {"ci_hi_points", f.ci_hi_points}};
  }
  for (const auto& [set, bins] : factors) {
    for (const FactorBin& b : bins) j["factors"][set].push_back(BinJson(b));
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
                {"onboarding_search_index_s", speed.onboarding_search_index_s},
                {"estimate_ms", speed.estimate_ms},       {"preprocess_ms", speed.preprocess_ms},
                {"ae_ms", speed.ae_ms},                   {"retrieval_ms", speed.retrieval_ms},
                {"ist_ms", speed.ist_ms},                 {"ransac_ms", speed.ransac_ms}};
  j["query_rotations"] = query_rotations;
  j["canonical_crops"] = canonical_crops;
  j["angle_search"] = angle_search;
  j["angle_search_grid"] = angle_search_grid;
  j["angle_search_views"] = angle_search_views;
  j["angle_search_keep_crop0"] = angle_search_keep_crop0;
  j["angle_search_scoring"] = angle_search_scoring;
  j["canonical_reuse_deg"] = canonical_reuse_deg;
  j["similarity_bf16"] = similarity_bf16;
  j["refine_translation"] = refine_translation;
  j["correct_off_axis"] = correct_off_axis;
  for (const auto& [set, list] : object_symmetries) j["object_symmetries"][set] = list;
  j["weights"] = weights_info;
  return j;
}

std::string ModelEvaluationReport::Markdown() const {
  std::ostringstream s;
  s << "Estimator: ";
  if (angle_search > 0) {
    s << "an angle search among " << (angle_search_views > 0 ? std::to_string(angle_search_views) : "all")
      << " templates rotated by " << angle_search << " angles (" << angle_search_grid << " x " << angle_search_grid
      << " cells" << (angle_search_scoring == "cell" ? ", cell-aligned scores" : "") << "), then "
      << (angle_search_keep_crop0 ? "crop 0 and the best angle's crop, " : "the best angle's crop, ");
  } else {
    s << query_rotations << " query crop(s), ";
  }
  s << canonical_crops << " canonical crop(s)"
    << (canonical_crops > 0 && canonical_reuse_deg > 0
            ? " (none within " + Fixed(canonical_reuse_deg, 1) + "° of its hypothesis's crop)"
            : "")
    << (refine_translation ? ", refine_translation" : "") << (correct_off_axis ? ", correct_off_axis" : "")
    << (similarity_bf16 ? ", bf16 similarities" : ", fp32 similarities") << ".\n\n";
  s << "| set | rotations | mask | mean IoU | queries | top-1 < 20° | top-5 < 20° | median view err (°) | median "
       "in-plane err (°) | median scale err (%) | AR_MSSD | AR_MSPD | MSSD recall @0.1d | MSPD recall @10px |\n"
       "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [set, conditions] : sets) {
    for (const ConditionMetrics& m : conditions) {
      s << "| " << set << " | " << m.distribution << " | " << m.condition << " | " << Fixed(m.mean_iou, 3) << " | "
        << m.num_queries << " | " << Fixed(100 * m.top1_accuracy, 1) << " % | " << Fixed(100 * m.top5_accuracy, 1)
        << " % | " << Fixed(m.median_viewpoint_error_deg, 1) << " | " << Fixed(m.median_inplane_error_deg, 1) << " | "
        << Fixed(100 * m.median_scale_error, 1) << " | " << Fixed(m.ar_mssd, 3) << " | " << Fixed(m.ar_mspd, 3)
        << " | " << Fixed(m.mssd_recall.size() > 1 ? m.mssd_recall[1] : 0, 3) << " | "
        << Fixed(m.mspd_recall.size() > 1 ? m.mspd_recall[1] : 0, 3) << " |\n";
    }
  }
  if (!object_symmetries.empty()) {
    s << "\nSymmetries honoured in the errors (besides the identity; D = discrete, C = continuous axes):\n\n";
    for (const auto& [set, list] : object_symmetries) {
      s << "- " << set << ":";
      for (const nlohmann::json& o : list) {
        s << " " << o.at("name").get<std::string>() << " " << o.at("symmetry_source").get<std::string>() << " D"
          << o.at("discrete").get<int>() << "/C" << o.at("continuous").get<int>() << ";";
      }
      s << "\n";
    }
  }
  if (!inplane_sweep.empty()) {
    s << "\nIn-plane sweep (the same views rotated about the ray; GT masks; top-1 < 20° in %, AR_MSPD):\n\n| set |";
    const std::vector<FactorBin>& first = inplane_sweep.begin()->second;
    for (const FactorBin& b : first) s << " " << b.label << "° |";
    s << " range (points) | range, 90 % interval | a flat curve's range, median / 95 % | views |\n|---|";
    for (size_t k = 0; k < first.size() + 4; ++k) s << "---|";
    s << "\n";
    for (const auto& [set, bins] : inplane_sweep) {
      s << "| " << set << " |";
      for (const FactorBin& b : bins) s << " " << Fixed(100 * b.top1_accuracy, 0) << " / " << Fixed(b.ar_mspd, 2) << " |";
      const SweepFlatness& f = inplane_sweep_flatness.at(set);
      s << " " << Fixed(f.range_points, 1) << " | " << Fixed(f.ci_lo_points, 1) << "-" << Fixed(f.ci_hi_points, 1)
        << " | " << Fixed(f.flat_median_points, 1) << " / " << Fixed(f.flat_p95_points, 1) << " | " << f.views
        << " |\n";
    }
  }
  if (!factors.empty()) {
    s << "\nFactors (GT masks, uniform + upright rotations):\n\n| set | factor | bin | queries | top-1 < 20° | "
         "AR_MSPD |\n|---|---|---|---|---|---|\n";
    for (const auto& [set, bins] : factors) {
      for (const FactorBin& b : bins) {
        if (b.num_queries == 0) continue;
        s << "| " << set << " | " << b.factor << " | " << b.label << " | " << b.num_queries << " | "
          << Fixed(100 * b.top1_accuracy, 1) << " % | " << Fixed(b.ar_mspd, 3) << " |\n";
      }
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
    << ", F_ae " << Fixed(speed.onboarding_ae_s, 2) << ", F_ist " << Fixed(speed.onboarding_ist_s, 2)
    << (speed.onboarding_search_index_s > 0 ? ", angle-search index " + Fixed(speed.onboarding_search_index_s, 2) : "")
    << "; "
    << speed.num_objects << " objects) |\n"
    << "| coarse pose per detection (ms) | " << Fixed(speed.estimate_ms, 1) << " (preprocess "
    << Fixed(speed.preprocess_ms, 1) << ", F_ae " << Fixed(speed.ae_ms, 1) << ", retrieval " << Fixed(speed.retrieval_ms, 1)
    << ", F_ist + heads " << Fixed(speed.ist_ms, 1) << ", RANSAC + recovery " << Fixed(speed.ransac_ms, 1) << "; "
    << speed.num_detections << " detections, "
    << (angle_search > 0 ? "the angle search in preprocess" : std::to_string(query_rotations) + " query crop(s)")
    << ") |\n";
  return s.str();
}

namespace {

// The columns that name a query, first in queries.csv and hypotheses.csv (so that the two join on them).
constexpr const char* kQueryKeyColumns = "set,object,distribution,query,sweep_angle_deg,condition,";
std::ostream& WriteQueryKey(std::ostream& csv, const EvaluatedQuery& r) {
  return csv << r.set << "," << r.object << "," << r.distribution << "," << r.query << "," << r.sweep_angle_deg << ","
             << r.condition << ",";
}

}  // namespace

std::string ModelEvaluationReport::QueriesCsv() const {
  std::ostringstream csv;
  csv << kQueryKeyColumns
      << "degradation,mask_iou,visible_fraction,success,"
         "top1_view_err_deg,best5_view_err_deg,final_view_err_deg,inplane_err_deg,scale_err,mssd_rel,mspd_px,"
         "inplane_deg,off_axis_deg,size_px,num_occluders,flat_light,query_rotation_deg,angle_search_deg,total_ms\n";
  for (const EvaluatedQuery& r : queries) {
    WriteQueryKey(csv, r) << r.degradation << "," << r.iou << "," << r.visible_fraction << "," << r.success << ","
                          << r.top1_view_err << "," << r.best5_view_err << "," << r.final_view_err << ","
                          << r.inplane_err << "," << r.scale_err << "," << r.mssd_rel << "," << r.mspd_px << ","
                          << r.inplane_deg << "," << r.off_axis_deg << "," << r.size_px << "," << r.num_occluders << ","
                          << r.flat_light << "," << r.query_rotation_deg << "," << r.angle_search_deg << ","
                          << r.timings.total_ms << "\n";
  }
  return csv.str();
}

std::string ModelEvaluationReport::HypothesesCsv() const {
  std::ostringstream csv;
  csv << kQueryKeyColumns
      << "rank,template_id,retrieval_rank,score,"
         "retrieval_score,num_inliers,num_correspondences,query_rotation_deg,silhouette_iou,view_err_deg\n";
  for (const EvaluatedQuery& r : queries) {
    for (size_t k = 0; k < r.hypotheses.size(); ++k) {
      const EvaluatedHypothesis& h = r.hypotheses[k];
      WriteQueryKey(csv, r) << k << "," << h.template_id << "," << h.retrieval_rank << "," << h.score << ","
                            << h.retrieval_score << "," << h.num_inliers << "," << h.num_correspondences << ","
                            << h.query_rotation_deg << "," << h.silhouette_iou << "," << h.view_err << "\n";
    }
  }
  return csv.str();
}

void WriteEvaluationFiles(const ModelEvaluationReport& report, const std::string& dir) {
  CreateDirs(dir);
  WriteTextFile(JoinPaths(dir, "queries.csv"), report.QueriesCsv());
  WriteTextFile(JoinPaths(dir, "hypotheses.csv"), report.HypothesesCsv());
  WriteJsonFile(JoinPaths(dir, "report.json"), report.ToJson());
  WriteTextFile(JoinPaths(dir, "report.md"), report.Markdown());
  WritePlots(report, dir);
}

}  // namespace gigapose
