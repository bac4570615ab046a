#include "gigapose/retrieval/local_similarity.h"

#include <cblas.h>
#include <oneapi/dnnl/dnnl.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <mutex>
#include <numeric>

#include "gigapose/util/check.h"
#include "gigapose/util/logging.h"

extern "C" char* openblas_get_corename(void);

namespace gigapose {
namespace {

// F.normalize over channels: x / max(||x||_2, 1e-12) for one contiguous D-vector (sum of squares in double,
// channel order, then a float division; both implementations use this so their vectors are bitwise equal).
void NormaliseVector(const float* x, int channels, float* out) {
  double sq = 0;
  for (int c = 0; c < channels; ++c) sq += static_cast<double>(x[c]) * x[c];
  const float norm = std::max(static_cast<float>(std::sqrt(sq)), 1e-12f);
  for (int c = 0; c < channels; ++c) out[c] = x[c] / norm;
}

// A channel-major map [D, P] transposed to patch-major [P, D] (blocked over channels).
void TransposeMap(const float* map, int channels, int num_patches, float* out) {
  constexpr int kBlock = 32;
  for (int c0 = 0; c0 < channels; c0 += kBlock) {
    const int c1 = std::min(channels, c0 + kBlock);
    for (int p = 0; p < num_patches; ++p)
      for (int c = c0; c < c1; ++c) out[static_cast<size_t>(p) * channels + c] = map[static_cast<size_t>(c) * num_patches + p];
  }
}

void CheckView(const FeatureMapsView& view, const LocalSimilarityOptions& options, const char* what) {
  GP_CHECK(view.data != nullptr) << "local_similarity: " << what << " features are null";
  GP_CHECK(view.num_maps > 0 && view.channels > 0) << "local_similarity: " << what << " features have shape ["
                                                   << view.num_maps << ", " << view.channels << ", ...]";
  GP_CHECK(view.grid == options.grid()) << "local_similarity: " << what << " feature grid " << view.grid
                                        << " != image_size / patch_size = " << options.grid();
}

void CheckMask(const std::vector<uint8_t>& mask, size_t expected, const char* what) {
  GP_CHECK(mask.size() == expected) << "local_similarity: " << what << " mask has " << mask.size()
                                    << " entries, expected " << expected;
  for (uint8_t m : mask) GP_CHECK(m <= 1) << "local_similarity: " << what << " mask value " << int(m) << " is not 0/1";
}

template <typename T>
std::vector<uint8_t> PatchMaskImpl(const T* mask, int height, int width, int grid) {
  GP_CHECK(mask != nullptr && height > 0 && width > 0 && grid > 0)
      << "PatchMaskFromImageMask: bad mask " << height << "x" << width << " for grid " << grid;
  std::vector<uint8_t> out(static_cast<size_t>(grid) * grid);
  // PyTorch nearest (legacy): src = min(floor(dst * (in / out)), in - 1), scale computed in float.
  const float sy = static_cast<float>(height) / grid, sx = static_cast<float>(width) / grid;
  for (int i = 0; i < grid; ++i) {
    const int y = std::min(static_cast<int>(std::floor(i * sy)), height - 1);
    for (int j = 0; j < grid; ++j) {
      const int x = std::min(static_cast<int>(std::floor(j * sx)), width - 1);
      out[i * grid + j] = mask[static_cast<int64_t>(y) * width + x] != 0 ? 1 : 0;
    }
  }
  return out;
}

// max(0, max_c x[c]).
float BlockMax(const float* x, int64_t n) {
  int64_t c = 0;
  float r = 0.f;
#if defined(__SSE2__)
  __m128 m = _mm_setzero_ps();
  for (; c + 4 <= n; c += 4) m = _mm_max_ps(m, _mm_loadu_ps(x + c));
  alignas(16) float t[4];
  _mm_store_ps(t, m);
  r = std::max(std::max(t[0], t[1]), std::max(t[2], t[3]));
#endif
  for (; c < n; ++c) r = std::max(r, x[c]);
  return r;
}

// Running thresholded column max / first argmax: v' = v >= thr ? v : 0; if v' > best: best = v', arg = t.
void ColumnUpdate(const float* row, int64_t n, float thr, int t, float* best, int* arg) {
  int64_t c = 0;
#if defined(__SSE2__)
  const __m128 vthr = _mm_set1_ps(thr);
  const __m128i vt = _mm_set1_epi32(t);
  for (; c + 4 <= n; c += 4) {
    __m128 v = _mm_loadu_ps(row + c);
    v = _mm_and_ps(v, _mm_cmpge_ps(v, vthr));
    const __m128 b = _mm_loadu_ps(best + c);
    const __m128 gt = _mm_cmpgt_ps(v, b);
    _mm_storeu_ps(best + c, _mm_or_ps(_mm_and_ps(gt, v), _mm_andnot_ps(gt, b)));
    const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(arg + c));
    const __m128i g = _mm_castps_si128(gt);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(arg + c), _mm_or_si128(_mm_and_si128(g, vt), _mm_andnot_si128(g, a)));
  }
#endif
  for (; c < n; ++c) {
    const float v = row[c] >= thr ? row[c] : 0.f;
    if (v > best[c]) best[c] = v, arg[c] = t;
  }
}

// C[M x N] = A[M x K] * B[N x K]^T, all row-major (oneDNN sgemm; its kernels are chosen from CPUID).
void SgemmNT(int64_t M, int64_t N, int64_t K, const float* A, const float* B, float* C, int64_t ldc) {
  const dnnl_status_t status = dnnl_sgemm('N', 'T', M, N, K, 1.f, A, K, B, K, 0.f, C, ldc);
  GP_CHECK(status == dnnl_success) << "dnnl_sgemm(" << M << " x " << N << " x " << K << ") failed with status "
                                   << static_cast<int>(status);
}

}  // namespace

std::string BlasCoreName() {
  const char* name = openblas_get_corename();
  return name ? name : "";
}

void LogBlasCore() {
  const std::string core = BlasCoreName();
  if (core == "Prescott" || core == "Core2" || core == "Penryn" || core == "Nehalem" || core == "Sandybridge") {
    GP_LOG(WARNING) << "OpenBLAS uses the '" << core << "' kernels (CPU not recognised): fp32 network layers are "
                    << "several times slower; run the networks in bf16 (oneDNN), or set OPENBLAS_CORETYPE=SkylakeX "
                    << "(or Haswell) in the environment";
  } else {
    GP_LOG(INFO) << "OpenBLAS kernels: " << core;
  }
}

void LocalSimilarityOptions::Check() const {
  GP_CHECK(k >= 1) << "LocalSimilarityOptions.k = " << k << " must be >= 1";
  // > 0: the fast path relies on thresholded similarities being either 0 or >= sim_threshold > 0.
  GP_CHECK(std::isfinite(sim_threshold) && sim_threshold > 0)
      << "LocalSimilarityOptions.sim_threshold = " << sim_threshold << " must be > 0";
  GP_CHECK(patch_threshold >= 0) << "LocalSimilarityOptions.patch_threshold = " << patch_threshold << " must be >= 0";
  GP_CHECK(patch_size > 0 && image_size > 0 && image_size % patch_size == 0)
      << "LocalSimilarityOptions: image_size " << image_size << " must be a positive multiple of patch_size "
      << patch_size;
}

std::vector<uint8_t> PatchMaskFromImageMask(const float* mask, int height, int width, int grid) {
  return PatchMaskImpl(mask, height, width, grid);
}
std::vector<uint8_t> PatchMaskFromImageMask(const uint8_t* mask, int height, int width, int grid) {
  return PatchMaskImpl(mask, height, width, grid);
}

std::vector<uint8_t> PatchMaskFromImageMask(const cv::Mat& mask, int grid) {
  GP_CHECK(mask.channels() == 1 && (mask.depth() == CV_8U || mask.depth() == CV_32F))
      << "PatchMaskFromImageMask: mask must be single-channel CV_8U or CV_32F, got type " << mask.type() << " ("
      << mask.cols << "x" << mask.rows << ")";
  const cv::Mat m = mask.isContinuous() ? mask : mask.clone();
  if (m.depth() == CV_8U) return PatchMaskImpl(m.ptr<uint8_t>(), m.rows, m.cols, grid);
  return PatchMaskImpl(m.ptr<float>(), m.rows, m.cols, grid);
}

LocalSimilarityReport FinishLocalSimilarity(const SimilarityReductions& red, const std::vector<uint8_t>& query_mask,
                                            const std::vector<uint8_t>& template_masks, int num_templates,
                                            const LocalSimilarityOptions& options) {
  const int G = options.grid(), P = G * G;
  const float thr = static_cast<float>(options.sim_threshold);
  const double radius = options.patch_threshold;
  GP_CHECK(red.score_q.size() == static_cast<size_t>(num_templates) * P &&
           red.idx_t.size() == static_cast<size_t>(num_templates) * P)
      << "FinishLocalSimilarity: reductions sized " << red.score_q.size() << " for " << num_templates << " templates";
  LocalSimilarityReport report;
  report.query_mask = query_mask;
  report.num_valid_query_patches = static_cast<int>(std::count(query_mask.begin(), query_mask.end(), 1));
  report.template_scores.assign(num_templates, 0.f);
  std::vector<uint8_t> keep(static_cast<size_t>(num_templates) * P, 0);
  for (int n = 0; n < num_templates; ++n) {
    const float* sq = &red.score_q[static_cast<size_t>(n) * P];
    const float* st = &red.score_t[static_cast<size_t>(n) * P];
    const int* iq = &red.idx_q[static_cast<size_t>(n) * P];
    const int* it = &red.idx_t[static_cast<size_t>(n) * P];
    const uint8_t* mt = &template_masks[static_cast<size_t>(n) * P];
    double sum = 0;
    for (int t = 0; t < P; ++t) {
      if (!(sq[t] >= thr)) continue;                         // mask_sim
      const int s = iq[t];
      const int tc = it[s];                                  // the cycle t -> s -> t'
      const double dx = tc % G - t % G, dy = tc / G - t / G;
      if (!(std::sqrt(dx * dx + dy * dy) <= radius)) continue;
      if (!(st[s] >= thr)) continue;                         // template-side score at the cycle
      // mask_nz quirk: idx_t is indexed at the QUERY index t (matching.py), and s must not be 0.
      if (!(query_mask[t] && mt[s] && it[t] != 0 && s != 0)) continue;
      keep[static_cast<size_t>(n) * P + t] = 1;
      sum += sq[t];
    }
    report.template_scores[n] = static_cast<float>(sum / P);
  }
  std::vector<int> order(num_templates);
  std::iota(order.begin(), order.end(), 0);
  const int k = std::min(options.k, num_templates);
  // torch.topk: descending; on exact ties this port takes the lower template id first.
  std::partial_sort(order.begin(), order.begin() + k, order.end(), [&](int a, int b) {
    const float sa = report.template_scores[a], sb = report.template_scores[b];
    return sa > sb || (sa == sb && a < b);
  });
  for (int r = 0; r < k; ++r) {
    const int n = order[r];
    RetrievalCandidate c;
    c.template_id = n;
    c.score = report.template_scores[n];
    c.score_pts.assign(red.score_q.begin() + static_cast<size_t>(n) * P,
                       red.score_q.begin() + static_cast<size_t>(n + 1) * P);
    for (int t = 0; t < P; ++t) {
      if (!keep[static_cast<size_t>(n) * P + t]) continue;
      const int s = red.idx_q[static_cast<size_t>(n) * P + t];
      PatchMatch m;
      m.query = {t % G, t / G};
      m.templ = {s % G, s / G};
      m.similarity = c.score_pts[t];
      c.matches.push_back(m);
    }
    report.candidates.push_back(std::move(c));
  }
  return report;
}

LocalSimilarityReport LocalSimilarityNaive(const FeatureMapsView& templates, const std::vector<uint8_t>& template_masks,
                                           const FeatureMapsView& query, const std::vector<uint8_t>& query_mask,
                                           const LocalSimilarityOptions& options) {
  options.Check();
  CheckView(templates, options, "template");
  CheckView(query, options, "query");
  GP_CHECK(query.num_maps == 1 && query.channels == templates.channels)
      << "LocalSimilarityNaive: query shape [" << query.num_maps << ", " << query.channels
      << "] does not match 1 map of " << templates.channels << " channels";
  const int N = templates.num_maps, D = templates.channels, P = options.num_patches();
  CheckMask(template_masks, static_cast<size_t>(N) * P, "template");
  CheckMask(query_mask, P, "query");
  const float thr = static_cast<float>(options.sim_threshold);

  std::vector<float> q(static_cast<size_t>(P) * D), s(static_cast<size_t>(P) * D), sim(static_cast<size_t>(P) * P);
  std::vector<float> tr(static_cast<size_t>(P) * D);
  TransposeMap(query.data, D, P, tr.data());
  for (int p = 0; p < P; ++p) NormaliseVector(&tr[static_cast<size_t>(p) * D], D, &q[static_cast<size_t>(p) * D]);
  SimilarityReductions red;
  red.score_q.assign(static_cast<size_t>(N) * P, 0.f);
  red.score_t.assign(static_cast<size_t>(N) * P, 0.f);
  red.idx_q.assign(static_cast<size_t>(N) * P, 0);
  red.idx_t.assign(static_cast<size_t>(N) * P, 0);
  for (int n = 0; n < N; ++n) {
    const float* map = templates.data + n * templates.map_stride();
    TransposeMap(map, D, P, tr.data());
    for (int p = 0; p < P; ++p) NormaliseVector(&tr[static_cast<size_t>(p) * D], D, &s[static_cast<size_t>(p) * D]);
    SgemmNT(P, P, D, q.data(), s.data(), sim.data(), P);
    const uint8_t* mt = &template_masks[static_cast<size_t>(n) * P];
    for (int t = 0; t < P; ++t) {
      for (int j = 0; j < P; ++j) {
        float v = sim[t * P + j] * static_cast<float>(mt[j]) * static_cast<float>(query_mask[t]);
        if (v < thr) v = 0.f;
        sim[t * P + j] = v;
      }
    }
    // max/argmax along each direction, first index on ties (PyTorch CPU).
    for (int t = 0; t < P; ++t) {
      float best = sim[t * P];
      int arg = 0;
      for (int j = 1; j < P; ++j)
        if (sim[t * P + j] > best) best = sim[t * P + j], arg = j;
      red.score_q[static_cast<size_t>(n) * P + t] = best;
      red.idx_q[static_cast<size_t>(n) * P + t] = arg;
    }
    for (int j = 0; j < P; ++j) {
      float best = sim[j];
      int arg = 0;
      for (int t = 1; t < P; ++t)
        if (sim[t * P + j] > best) best = sim[t * P + j], arg = t;
      red.score_t[static_cast<size_t>(n) * P + j] = best;
      red.idx_t[static_cast<size_t>(n) * P + j] = arg;
    }
  }
  return FinishLocalSimilarity(red, query_mask, template_masks, N, options);
}

TemplateIndex::TemplateIndex(const FeatureMapsView& templates, const std::vector<uint8_t>& template_masks,
                           const LocalSimilarityOptions& options)
    : options_(options), num_templates_(templates.num_maps), channels_(templates.channels), masks_(template_masks) {
  options_.Check();
  CheckView(templates, options_, "template");
  static std::once_flag blas_logged;
  std::call_once(blas_logged, LogBlasCore);
  const int N = num_templates_, D = channels_, P = options_.num_patches();
  CheckMask(template_masks, static_cast<size_t>(N) * P, "template");
  offsets_.assign(N + 1, 0);
  for (int n = 0; n < N; ++n)
    offsets_[n + 1] = offsets_[n] + std::count(masks_.begin() + static_cast<size_t>(n) * P,
                                               masks_.begin() + static_cast<size_t>(n + 1) * P, 1);
  features_.resize(static_cast<size_t>(offsets_[N]) * D);
  patch_index_.resize(offsets_[N]);
  std::vector<float> tr(static_cast<size_t>(P) * D);
  for (int n = 0; n < N; ++n) {
    TransposeMap(templates.data + n * templates.map_stride(), D, P, tr.data());
    int64_t row = offsets_[n];
    for (int p = 0; p < P; ++p) {
      if (!masks_[static_cast<size_t>(n) * P + p]) continue;
      NormaliseVector(&tr[static_cast<size_t>(p) * D], D, &features_[static_cast<size_t>(row) * D]);
      patch_index_[row++] = p;
    }
  }
}

LocalSimilarityReport TemplateIndex::Search(const FeatureMapsView& query, const std::vector<uint8_t>& query_mask) const {
  return SearchBatch(query, {query_mask}).front();
}

std::vector<LocalSimilarityReport> TemplateIndex::SearchBatch(
    const FeatureMapsView& queries, const std::vector<std::vector<uint8_t>>& query_masks) const {
  GP_CHECK(num_templates_ > 0) << "TemplateIndex::SearchBatch: empty bank";
  CheckView(queries, options_, "query");
  GP_CHECK(queries.channels == channels_) << "TemplateIndex::SearchBatch: query has " << queries.channels
                                          << " channels, templates " << channels_;
  GP_CHECK(static_cast<int>(query_masks.size()) == queries.num_maps)
      << "TemplateIndex::SearchBatch: " << query_masks.size() << " masks for " << queries.num_maps << " queries";
  const int B = queries.num_maps, N = num_templates_, D = channels_, P = options_.num_patches();
  const float thr = static_cast<float>(options_.sim_threshold);

  // Gather the valid query patches of every detection (ascending patch index), normalised, [rows, D].
  std::vector<int> row_begin(B + 1, 0), row_patch;
  for (int b = 0; b < B; ++b) {
    CheckMask(query_masks[b], P, "query");
    for (int p = 0; p < P; ++p)
      if (query_masks[b][p]) row_patch.push_back(p);
    row_begin[b + 1] = static_cast<int>(row_patch.size());
  }
  const int rows = row_begin[B];
  std::vector<float> q(static_cast<size_t>(rows) * D);
  std::vector<float> tr(static_cast<size_t>(P) * D);
  for (int b = 0; b < B; ++b) {
    if (row_begin[b + 1] == row_begin[b]) continue;
    TransposeMap(queries.data + b * queries.map_stride(), D, P, tr.data());
    for (int r = row_begin[b]; r < row_begin[b + 1]; ++r)
      NormaliseVector(&tr[static_cast<size_t>(row_patch[r]) * D], D, &q[static_cast<size_t>(r) * D]);
  }

  std::vector<SimilarityReductions> red(B);
  for (auto& r : red) {
    r.score_q.assign(static_cast<size_t>(N) * P, 0.f);
    r.score_t.assign(static_cast<size_t>(N) * P, 0.f);
    r.idx_q.assign(static_cast<size_t>(N) * P, 0);
    r.idx_t.assign(static_cast<size_t>(N) * P, 0);
  }
  if (rows > 0) {
    // Templates in groups so that one GEMM output block is around 2^20 floats (4 MB): large enough for oneDNN to
    // use both cores well (2^18 was 12 % slower on 2 cores), small enough to stay in the L3.
    const int64_t target_cols = std::max<int64_t>(P, (int64_t{1} << 20) / rows);
    std::vector<float> sim;
    std::vector<float> col_best;
    std::vector<int> col_arg;
    for (int n0 = 0; n0 < N;) {
      int n1 = n0 + 1;
      while (n1 < N && offsets_[n1 + 1] - offsets_[n0] <= target_cols) ++n1;
      const int64_t c0 = offsets_[n0], cols = offsets_[n1] - c0;
      if (cols > 0) {
        sim.resize(static_cast<size_t>(rows) * cols);
        SgemmNT(rows, cols, D, q.data(), &features_[static_cast<size_t>(c0) * D], sim.data(), cols);
        for (int b = 0; b < B; ++b) {
          SimilarityReductions& rb = red[b];
          // Query -> template, per row and template block. Thresholded values are 0 or >= thr > 0, so the
          // thresholded max is the raw max when that is >= thr (first index holding it), else 0 at patch 0
          // (the dense argmax of an all-zero row).
          for (int r = row_begin[b]; r < row_begin[b + 1]; ++r) {
            const float* srow = &sim[static_cast<size_t>(r) * cols];
            const int t = row_patch[r];
            for (int n = n0; n < n1; ++n) {
              const int64_t begin = offsets_[n] - c0, len = offsets_[n + 1] - offsets_[n];
              const float m = BlockMax(srow + begin, len);
              float best = 0.f;
              int arg = 0;
              if (m >= thr) {
                int64_t c = begin;
                while (srow[c] != m) ++c;
                best = m;
                arg = patch_index_[c0 + c];
              }
              rb.score_q[static_cast<size_t>(n) * P + t] = best;
              rb.idx_q[static_cast<size_t>(n) * P + t] = arg;
            }
          }
          // Template -> query: per column, over this detection's rows in ascending query patch order.
          col_best.assign(cols, 0.f);
          col_arg.assign(cols, 0);
          for (int r = row_begin[b]; r < row_begin[b + 1]; ++r)
            ColumnUpdate(&sim[static_cast<size_t>(r) * cols], cols, thr, row_patch[r], col_best.data(), col_arg.data());
          for (int n = n0; n < n1; ++n)
            for (int64_t c = offsets_[n] - c0; c < offsets_[n + 1] - c0; ++c) {
              const int s = patch_index_[c0 + c];
              rb.score_t[static_cast<size_t>(n) * P + s] = col_best[c];
              rb.idx_t[static_cast<size_t>(n) * P + s] = col_arg[c];
            }
        }
      }
      n0 = n1;
    }
  }
  std::vector<LocalSimilarityReport> out;
  out.reserve(B);
  for (int b = 0; b < B; ++b) out.push_back(FinishLocalSimilarity(red[b], query_masks[b], masks_, N, options_));
  return out;
}

}  // namespace gigapose
