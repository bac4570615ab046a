#include "gigapose/retrieval/local_similarity.h"

#include <cblas.h>
#include <oneapi/dnnl/dnnl.h>
#include <oneapi/dnnl/dnnl.hpp>
#if defined(__x86_64__)
#include <immintrin.h>
#elif defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstring>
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
float BlockMaxSse2(const float* x, int64_t n) {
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
void ColumnUpdateSse2(const float* row, int64_t n, float thr, int t, float* best, int* arg) {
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

// The first c with x[c] == m (m is in x[0, n)).
int64_t FindFirstScalar(const float* x, float m) {
  int64_t c = 0;
  while (x[c] != m) ++c;
  return c;
}

#if defined(__x86_64__)
// The same three with 8 lanes (AVX2, chosen at run time; the build targets baseline x86-64).
__attribute__((target("avx2"))) float BlockMaxAvx2(const float* x, int64_t n) {
  int64_t c = 0;
  __m256 m = _mm256_setzero_ps();
  for (; c + 8 <= n; c += 8) m = _mm256_max_ps(m, _mm256_loadu_ps(x + c));
  alignas(32) float t[8];
  _mm256_store_ps(t, m);
  float r = 0.f;
  for (float v : t) r = std::max(r, v);
  for (; c < n; ++c) r = std::max(r, x[c]);
  return r;
}

__attribute__((target("avx2"))) void ColumnUpdateAvx2(const float* row, int64_t n, float thr, int t, float* best,
                                                      int* arg) {
  int64_t c = 0;
  const __m256 vthr = _mm256_set1_ps(thr);
  const __m256 vt = _mm256_castsi256_ps(_mm256_set1_epi32(t));
  for (; c + 8 <= n; c += 8) {
    __m256 v = _mm256_loadu_ps(row + c);
    v = _mm256_and_ps(v, _mm256_cmp_ps(v, vthr, _CMP_GE_OQ));
    const __m256 b = _mm256_loadu_ps(best + c);
    const __m256 gt = _mm256_cmp_ps(v, b, _CMP_GT_OQ);
    _mm256_storeu_ps(best + c, _mm256_blendv_ps(b, v, gt));
    const __m256 a = _mm256_loadu_ps(reinterpret_cast<const float*>(arg + c));
    _mm256_storeu_ps(reinterpret_cast<float*>(arg + c), _mm256_blendv_ps(a, vt, gt));
  }
  for (; c < n; ++c) {
    const float v = row[c] >= thr ? row[c] : 0.f;
    if (v > best[c]) best[c] = v, arg[c] = t;
  }
}

__attribute__((target("avx2"))) int64_t FindFirstAvx2(const float* x, int64_t n, float m) {
  const __m256 vm = _mm256_set1_ps(m);
  int64_t c = 0;
  for (; c + 8 <= n; c += 8) {
    const int bits = _mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(x + c), vm, _CMP_EQ_OQ));
    if (bits != 0) return c + __builtin_ctz(bits);
  }
  return c + FindFirstScalar(x + c, m);
}

bool HasAvx2() {
  static const bool has = (__builtin_cpu_init(), __builtin_cpu_supports("avx2"));
  return has;
}
float BlockMax(const float* x, int64_t n) { return HasAvx2() ? BlockMaxAvx2(x, n) : BlockMaxSse2(x, n); }
int64_t FindFirst(const float* x, int64_t n, float m) {
  return HasAvx2() ? FindFirstAvx2(x, n, m) : FindFirstScalar(x, m);
}
void ColumnUpdate(const float* row, int64_t n, float thr, int t, float* best, int* arg) {
  HasAvx2() ? ColumnUpdateAvx2(row, n, thr, t, best, arg) : ColumnUpdateSse2(row, n, thr, t, best, arg);
}
#else
float BlockMax(const float* x, int64_t n) { return BlockMaxSse2(x, n); }
int64_t FindFirst(const float* x, int64_t, float m) { return FindFirstScalar(x, m); }
void ColumnUpdate(const float* row, int64_t n, float thr, int t, float* best, int* arg) {
  ColumnUpdateSse2(row, n, thr, t, best, arg);
}
#endif

// C[M x N] = A[M x K] * B[N x K]^T, all row-major (oneDNN sgemm; its kernels are chosen from CPUID).
void SgemmNT(int64_t M, int64_t N, int64_t K, const float* A, const float* B, float* C, int64_t ldc) {
  const dnnl_status_t status = dnnl_sgemm('N', 'T', M, N, K, 1.f, A, K, B, K, 0.f, C, ldc);
  GP_CHECK(status == dnnl_success) << "dnnl_sgemm(" << M << " x " << N << " x " << K << ") failed with status "
                                   << static_cast<int>(status);
}

// float -> bfloat16, round to nearest even (finite inputs: unit vectors here).
uint16_t ToBf16(float x) {
  uint32_t u;
  std::memcpy(&u, &x, sizeof(u));
  return static_cast<uint16_t>((u + 0x7fffu + ((u >> 16) & 1u)) >> 16);
}

void ToBf16(const float* x, size_t n, uint16_t* out) {
  for (size_t i = 0; i < n; ++i) out[i] = ToBf16(x[i]);
}

int64_t RoundUp(int64_t x, int64_t step) { return (x + step - 1) / step * step; }

// C[M x N] (f32, leading dimension ldc) = A[M x K] * B[N x K]^T, A and B bfloat16 row-major: a oneDNN matmul
// with f32 accumulation (AVX512-BF16 where the CPU has it). Fixed shapes (oneDNN caches one primitive per shape;
// the callers pad M and N to few values). False when this CPU's oneDNN has no bf16 matmul.
bool MatmulBf16NT(int64_t M, int64_t N, int64_t K, const uint16_t* A, const uint16_t* B, float* C, int64_t ldc) {
  using dnnl::memory;
  static const dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  const memory::desc a_desc({M, K}, memory::data_type::bf16, memory::dims{K, 1});
  const memory::desc b_desc({K, N}, memory::data_type::bf16, memory::dims{1, K});
  const memory::desc c_desc({M, N}, memory::data_type::f32, memory::dims{ldc, 1});
  dnnl::matmul::primitive_desc pd;
  try {
    pd = dnnl::matmul::primitive_desc(dnnl::matmul::desc(a_desc, b_desc, c_desc), engine);
  } catch (const dnnl::error&) {
    return false;
  }
  dnnl::stream stream(engine);
  const memory a(a_desc, engine, const_cast<uint16_t*>(A)), b(b_desc, engine, const_cast<uint16_t*>(B));
  const memory c(c_desc, engine, C);
  dnnl::matmul(pd).execute(stream, {{DNNL_ARG_SRC, a}, {DNNL_ARG_WEIGHTS, b}, {DNNL_ARG_DST, c}});
  stream.wait();
  return true;
}

// Whether bf16 matmuls run on this CPU (tried once; logs when they do not).
bool Bf16MatmulAvailable() {
  static const bool available = [] {
    const uint16_t one[16] = {0x3f80, 0x3f80, 0x3f80, 0x3f80, 0x3f80, 0x3f80, 0x3f80, 0x3f80,
                              0x3f80, 0x3f80, 0x3f80, 0x3f80, 0x3f80, 0x3f80, 0x3f80, 0x3f80};
    float c = 0;
    const bool ok = MatmulBf16NT(1, 1, 16, one, one, &c, 1) && c == 16.f;
    if (!ok) {
      GP_LOG(WARNING) << "oneDNN has no bf16 matmul on this CPU: the patch similarities run in fp32";
    }
    return ok;
  }();
  return available;
}

// One detection's rows of a similarity block: rows [num_rows, ld] (row r = valid query patch patch[r], ascending).
struct GroupRows {
  const float* rows;
  int64_t ld;
  const int* patch;
  int num_rows;
};

// The reductions of template n, whose valid patches are the block's columns [begin, begin + len) (template patch
// index of column c: patch_index[c - begin]), into red's row n: query -> template (score_q, idx_q; per row) and
// template -> query (score_t, idx_t; per column, rows in ascending query patch order). Thresholded values are 0 or
// >= thr > 0, so the thresholded max of a row is its raw max when that is >= thr (first column holding it), else 0
// at patch 0 (the dense argmax of an all-zero row). Both reductions read each row segment once, while it is in L1.
void ReduceTemplate(const GroupRows& g, int64_t begin, int64_t len, const int* patch_index, float thr, int n, int P,
                    SimilarityReductions* red, std::vector<float>* col_best, std::vector<int>* col_arg) {
  col_best->assign(len, 0.f);
  col_arg->assign(len, 0);
  float* score_q = &red->score_q[static_cast<size_t>(n) * P];
  int* idx_q = &red->idx_q[static_cast<size_t>(n) * P];
  for (int r = 0; r < g.num_rows; ++r) {
    const float* segment = g.rows + static_cast<size_t>(r) * g.ld + begin;
    const int t = g.patch[r];
    const float m = BlockMax(segment, len);
    float best = 0.f;
    int arg = 0;
    if (m >= thr) {
      best = m;
      arg = patch_index[FindFirst(segment, len, m)];
    }
    score_q[t] = best;
    idx_q[t] = arg;
    ColumnUpdate(segment, len, thr, t, col_best->data(), col_arg->data());
  }
  for (int64_t c = 0; c < len; ++c) {
    const int s = patch_index[c];
    red->score_t[static_cast<size_t>(n) * P + s] = (*col_best)[c];
    red->idx_t[static_cast<size_t>(n) * P + s] = (*col_arg)[c];
  }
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
  if (options_.bf16 && Bf16MatmulAvailable()) {
    // Zero rows after the last template: a GEMM over a group padded to kBf16ColumnStep reads into them.
    features_bf16_.assign(static_cast<size_t>(offsets_[N] + kBf16ColumnStep) * D, 0);
    ToBf16(features_.data(), features_.size(), features_bf16_.data());
    std::vector<float>().swap(features_);  // the searches read only the bf16 copy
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
  // bf16: the query rows padded with zero rows to a multiple of kBf16RowStep (fewer GEMM shapes).
  const bool bf16 = !features_bf16_.empty();
  std::vector<uint16_t> q_bf16;
  if (bf16 && rows > 0) {
    q_bf16.assign(static_cast<size_t>(RoundUp(rows, kBf16RowStep)) * D, 0);
    ToBf16(q.data(), q.size(), q_bf16.data());
  }
  if (rows > 0) {
    // Templates in groups so that one GEMM output block is around 2^20 floats (4 MB): large enough for oneDNN to
    // use both cores well (2^18 was 12 % slower on 2 cores), small enough to stay in the L3.
    const int64_t target_cols = std::max<int64_t>(P, (int64_t{1} << 20) / rows);
    std::vector<float> sim, col_best;
    std::vector<int> col_arg;
    for (int n0 = 0; n0 < N;) {
      int n1 = n0 + 1;
      while (n1 < N && offsets_[n1 + 1] - offsets_[n0] <= target_cols) ++n1;
      const int64_t c0 = offsets_[n0], cols = offsets_[n1] - c0;
      if (cols > 0) {
        // sim [rows, ld]: the similarities of the group's columns (bf16: padded columns after them, unused).
        int64_t ld = cols;
        if (bf16) {
          ld = RoundUp(cols, kBf16ColumnStep);
          const int64_t rows_padded = RoundUp(rows, kBf16RowStep);
          sim.resize(static_cast<size_t>(rows_padded) * ld);
          GP_CHECK(MatmulBf16NT(rows_padded, ld, D, q_bf16.data(), &features_bf16_[static_cast<size_t>(c0) * D],
                                sim.data(), ld))
              << "oneDNN bf16 matmul (" << rows_padded << " x " << ld << " x " << D << ") failed";
        } else {
          sim.resize(static_cast<size_t>(rows) * cols);
          SgemmNT(rows, cols, D, q.data(), &features_[static_cast<size_t>(c0) * D], sim.data(), cols);
        }
        for (int b = 0; b < B; ++b) {
          const GroupRows group_rows{&sim[static_cast<size_t>(row_begin[b]) * ld], ld,
                                     &row_patch[row_begin[b]], row_begin[b + 1] - row_begin[b]};
          for (int n = n0; n < n1; ++n) {
            ReduceTemplate(group_rows, offsets_[n] - c0, offsets_[n + 1] - offsets_[n], &patch_index_[offsets_[n]],
                           thr, n, P, &red[b], &col_best, &col_arg);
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
