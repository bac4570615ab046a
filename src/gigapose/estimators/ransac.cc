#include "gigapose/estimators/ransac.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <set>

#include "gigapose/util/check.h"

namespace gigapose {
namespace {

struct Valid {
  std::vector<Eigen::Vector2d> src_px, tar_px;  // crop pixels (patch * patch_size)
};

Valid GatherValid(const std::vector<PatchMatch>& matches, const RansacOptions& options) {
  Valid v;
  for (const PatchMatch& m : matches) {
    v.src_px.emplace_back(m.templ.x * options.patch_size, m.templ.y * options.patch_size);
    v.tar_px.emplace_back(m.query.x * options.patch_size, m.query.y * options.patch_size);
  }
  return v;
}

// The reference's forward_ in float32, operation order as in ransac.py / lib3d/torch.py
// (affine_torch: A = R * scale; apply_affine: M[h,0] x + M[h,1] y + M[h,2]; error = ||tar - M src||).
void OneCorrespondence(const std::vector<PatchMatch>& matches, const Valid& v, const RansacOptions& options,
                       RansacReport* r) {
  const int N = static_cast<int>(matches.size());
  const float thr = static_cast<float>(options.pixel_threshold);
  std::vector<float> sx(N), sy(N), tx(N), ty(N);
  for (int i = 0; i < N; ++i) {
    sx[i] = static_cast<float>(v.src_px[i].x());
    sy[i] = static_cast<float>(v.src_px[i].y());
    tx[i] = static_cast<float>(v.tar_px[i].x());
    ty[i] = static_cast<float>(v.tar_px[i].y());
  }
  int best = -1, best_count = -1;
  float bm[6] = {1, 0, 0, 0, 1, 0};
  for (int i = 0; i < N; ++i) {
    const float scale = matches[i].scale, c = matches[i].cos, s = matches[i].sin;
    const float a00 = c * scale, a01 = -s * scale, a10 = s * scale, a11 = c * scale;
    const float ax = a00 * sx[i] + a01 * sy[i] + 0.f, ay = a10 * sx[i] + a11 * sy[i] + 0.f;
    const float t0 = tx[i] - ax, t1 = ty[i] - ay;
    int count = 0;
    for (int j = 0; j < N; ++j) {
      if (j == i) continue;
      const float px = a00 * sx[j] + a01 * sy[j] + t0, py = a10 * sx[j] + a11 * sy[j] + t1;
      const float dx = tx[j] - px, dy = ty[j] - py;
      if (std::sqrt(dx * dx + dy * dy) <= thr) ++count;
    }
    if (count > best_count) {  // torch.max: the first maximal hypothesis
      best_count = count;
      best = i;
      const float m[6] = {a00, a01, t0, a10, a11, t1};
      std::copy(m, m + 6, bm);
    }
  }
  r->best_hypothesis = best;
  r->query_crop_from_template_crop << bm[0], bm[1], bm[2], bm[3], bm[4], bm[5], 0, 0, 1;
  // Re-evaluate the winner's inlier list (same arithmetic as the count).
  const float scale = matches[best].scale, c = matches[best].cos, s = matches[best].sin;
  const float a00 = c * scale, a01 = -s * scale, a10 = s * scale, a11 = c * scale;
  for (int j = 0; j < N; ++j) {
    if (j == best) continue;
    const float px = a00 * sx[j] + a01 * sy[j] + bm[2], py = a10 * sx[j] + a11 * sy[j] + bm[5];
    const float dx = tx[j] - px, dy = ty[j] - py;
    if (std::sqrt(dx * dx + dy * dy) <= thr) r->inliers.push_back(j);
  }
  if (options.refine_translation && !r->inliers.empty()) {
    // Mean residual translation over the winner and its inliers.
    double sum_x = tx[best] - (a00 * sx[best] + a01 * sy[best]);
    double sum_y = ty[best] - (a10 * sx[best] + a11 * sy[best]);
    int count = 1;
    for (int j = 0; j < N; ++j) {
      if (j == best || !std::binary_search(r->inliers.begin(), r->inliers.end(), j)) continue;
      sum_x += tx[j] - (a00 * sx[j] + a01 * sy[j]);
      sum_y += ty[j] - (a10 * sx[j] + a11 * sy[j]);
      ++count;
    }
    r->query_crop_from_template_crop(0, 2) = sum_x / count;
    r->query_crop_from_template_crop(1, 2) = sum_y / count;
  }
  r->failed = best_count == 0;
  if (N == 1) r->reason = "a single valid correspondence: no validation set";
  else if (r->failed) r->reason = "no hypothesis has an inlier";
}

double Residual(const Eigen::Matrix3d& m, const Eigen::Vector2d& s, const Eigen::Vector2d& t) {
  return (t - (m.topLeftCorner<2, 2>() * s + m.topRightCorner<2, 1>())).norm();
}

void TwoCorrespondence(const Valid& v, const RansacOptions& options, RansacReport* r) {
  const int N = static_cast<int>(v.src_px.size());
  std::vector<std::pair<int, int>> pairs;
  const int64_t all = static_cast<int64_t>(N) * (N - 1) / 2;
  if (all <= options.max_pair_hypotheses) {
    for (int i = 0; i < N; ++i)
      for (int j = i + 1; j < N; ++j) pairs.emplace_back(i, j);
  } else {
    std::mt19937 rng(options.seed);
    std::uniform_int_distribution<int> u(0, N - 1);
    std::set<std::pair<int, int>> picked;
    while (static_cast<int>(picked.size()) < options.max_pair_hypotheses) {
      int i = u(rng), j = u(rng);
      if (i == j) continue;
      picked.emplace(std::min(i, j), std::max(i, j));
    }
    pairs.assign(picked.begin(), picked.end());
  }
  int best_count = -1;
  std::pair<int, int> best_pair{-1, -1};
  Eigen::Matrix3d best_m = Eigen::Matrix3d::Identity();
  for (const auto& [i, j] : pairs) {
    Eigen::Matrix3d m;
    if (!FitSimilarity2d({v.src_px[i], v.src_px[j]}, {v.tar_px[i], v.tar_px[j]}, &m)) continue;
    int count = 0;
    for (int k = 0; k < N; ++k)
      if (k != i && k != j && Residual(m, v.src_px[k], v.tar_px[k]) <= options.pixel_threshold) ++count;
    if (count > best_count) best_count = count, best_pair = {i, j}, best_m = m;
  }
  if (best_pair.first < 0) {
    r->failed = true;
    r->reason = "every pair has coincident template points";
    return;
  }
  std::vector<int> inl;
  for (int k = 0; k < N; ++k)
    if (k != best_pair.first && k != best_pair.second &&
        Residual(best_m, v.src_px[k], v.tar_px[k]) <= options.pixel_threshold)
      inl.push_back(k);
  if (options.refine_two_correspondence && !inl.empty()) {
    std::vector<Eigen::Vector2d> s{v.src_px[best_pair.first], v.src_px[best_pair.second]};
    std::vector<Eigen::Vector2d> t{v.tar_px[best_pair.first], v.tar_px[best_pair.second]};
    for (int k : inl) s.push_back(v.src_px[k]), t.push_back(v.tar_px[k]);
    Eigen::Matrix3d refined;
    if (FitSimilarity2d(s, t, &refined)) best_m = refined;
  }
  r->query_crop_from_template_crop = best_m;
  r->best_hypothesis = best_pair.first;
  r->inliers = inl;
  r->failed = best_count == 0;
  if (r->failed) r->reason = "no pair hypothesis has an inlier";
}

}  // namespace

void RansacOptions::Check() const {
  GP_CHECK(pixel_threshold >= 0 && std::isfinite(pixel_threshold))
      << "RansacOptions.pixel_threshold = " << pixel_threshold << " must be >= 0";
  GP_CHECK(patch_size > 0) << "RansacOptions.patch_size = " << patch_size << " must be > 0";
  GP_CHECK(num_patches > 0) << "RansacOptions.num_patches = " << num_patches << " must be > 0";
  GP_CHECK(max_pair_hypotheses > 0) << "RansacOptions.max_pair_hypotheses = " << max_pair_hypotheses;
}

bool FitSimilarity2d(const std::vector<Eigen::Vector2d>& src, const std::vector<Eigen::Vector2d>& tar,
                     Eigen::Matrix3d* query_from_template) {
  GP_CHECK(src.size() == tar.size() && !src.empty()) << "FitSimilarity2d: " << src.size() << " vs " << tar.size();
  Eigen::Vector2d ms = Eigen::Vector2d::Zero(), mt = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < src.size(); ++i) ms += src[i], mt += tar[i];
  ms /= static_cast<double>(src.size());
  mt /= static_cast<double>(src.size());
  double a = 0, b = 0, den = 0;
  for (size_t i = 0; i < src.size(); ++i) {
    const Eigen::Vector2d p = src[i] - ms, q = tar[i] - mt;
    a += p.x() * q.x() + p.y() * q.y();
    b += p.x() * q.y() - p.y() * q.x();
    den += p.squaredNorm();
  }
  if (!(den > 1e-12)) return false;
  a /= den;
  b /= den;
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  m(0, 0) = a, m(0, 1) = -b, m(1, 0) = b, m(1, 1) = a;
  m.topRightCorner<2, 1>() = mt - m.topLeftCorner<2, 2>() * ms;
  *query_from_template = m;
  return true;
}

RansacReport EstimateSimilarityRansac(const std::vector<PatchMatch>& matches, const RansacOptions& options) {
  options.Check();
  RansacReport r;
  const Valid v = GatherValid(matches, options);
  r.num_valid = static_cast<int>(matches.size());
  if (r.num_valid == 0) {
    r.reason = "no valid correspondence (M = identity, not failed, as the reference)";
  } else if (options.method == CorrespondenceMethod::kOneCorrespondence) {
    OneCorrespondence(matches, v, options, &r);
  } else if (r.num_valid < 2) {
    r.failed = true;
    r.reason = "two-correspondence RANSAC needs >= 2 valid correspondences";
  } else {
    TwoCorrespondence(v, options, &r);
  }
  r.num_inliers = static_cast<int>(r.inliers.size());
  return r;
}

std::vector<int> OrderCandidatesByScore(const std::vector<RansacReport>& reports) {
  std::vector<int> order(reports.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return reports[a].num_inliers > reports[b].num_inliers; });
  return order;
}

}  // namespace gigapose
