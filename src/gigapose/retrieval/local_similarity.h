#pragma once

// Nearest-template search with the GigaPose local patch similarity
// (docs/REFERENCE.md §4 "Patch mask" and §6; src/models/matching.py::LocalSimilarity.test).
//
// Terms: "query" = the detection crop (the reference's "tar"), "template" = a rendered view ("src").
// Patch grid: G x G patches (G = image_size / patch_size = 16), flat index i = row * G + col,
// patch location loc(i) = (x, y) = (i % G, i / G).
// Feature maps are float32, channel-major [D, G, G] per image (the reference's B x D x 16 x 16).
//
// Two implementations of the same algorithm:
//   * LocalSimilarityNaive: the dense form of the reference (all G^2 x G^2 similarities per template);
//   * TemplateIndex::Search / SearchBatch (the fast form, for production): computes only the similarities between
//     valid (mask = 1) query patches and valid template patches with one sgemm (oneDNN) over all templates,
//     then the same reductions. Masked-out similarities are exactly 0 in the reference, so the outputs are
//     the same: identical ids and points; scores equal up to the float rounding of the dot products.
// The fast form's cost is dominated by the sgemm, done by oneDNN (dnnl_sgemm), which dispatches on CPUID: Debian's
// OpenBLAS 0.3.21 picks its SSE3 kernels on this VM unless OPENBLAS_CORETYPE is set (see BlasCoreName).
// Torch-free.

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "gigapose/geometry/patch_grid.h"

namespace gigapose {

struct LocalSimilarityOptions {
  int k = 5;                    // top-K templates (configs/model/large.yaml testing_metric.k / matching.py k=5)
  double sim_threshold = 0.5;   // similarities below are set to 0; also the >= tests; must be > 0 (testing_metric.sim_threshold)
  int patch_threshold = 3;      // cycle radius in patch units, inclusive (testing_metric.patch_threshold)
  int image_size = 224;         // crop size in pixels (matching.py image_size)
  int patch_size = 14;          // ViT patch size in pixels (matching.py patch_size)
  // Not in the reference (fp32): TemplateIndex computes the similarities from bfloat16 unit vectors (f32
  // accumulation, oneDNN matmul; about 2x faster with AVX512-BF16). Each cosine moves by up to ~1e-2, so near-ties
  // between templates can swap. Falls back to fp32 (with a warning) where oneDNN has no bf16 matmul.
  bool bf16 = false;

  int grid() const { return image_size / patch_size; }      // 16
  int num_patches() const { return grid() * grid(); }       // 256; also the score divisor
  void Check() const;  // throws gigapose::Error naming the bad field
};

// A non-owning view of float32 feature maps [num_maps, channels, grid, grid] (row-major, contiguous).
struct FeatureMapsView {
  const float* data = nullptr;
  int num_maps = 0;
  int channels = 0;
  int grid = 0;  // height = width

  int64_t map_stride() const { return static_cast<int64_t>(channels) * grid * grid; }
};

// Patch mask (0/1 per patch, flat index row * G + col) from an image_size x image_size mask (row-major),
// by PyTorch F.interpolate(mode="nearest"): cell (i, j) takes pixel (row floor(i * H / G), column
// floor(j * W / G)) = (14 i, 14 j) for 224 / 16. A pixel counts as 1 when its value is != 0.
std::vector<uint8_t> PatchMaskFromImageMask(const float* mask, int height, int width, int grid);
std::vector<uint8_t> PatchMaskFromImageMask(const uint8_t* mask, int height, int width, int grid);
// cv::Mat version: single channel CV_8U or CV_32F; throws naming the type otherwise.
std::vector<uint8_t> PatchMaskFromImageMask(const cv::Mat& mask, int grid);

struct RetrievalCandidate {
  int template_id = -1;
  float score = 0;                 // sum of kept max-similarities / G^2
  std::vector<float> score_pts;    // [G^2] best thresholded masked similarity per query patch (not filtered)
  // The kept patch correspondences (the reference's tar_pts / src_pts rows that are not (-1, -1)), in query
  // patch order t = y * G + x; similarity = score_pts[t]. The regression heads fill their predictions later.
  std::vector<PatchMatch> matches;
  int num_kept() const { return static_cast<int>(matches.size()); }
};

struct LocalSimilarityReport {
  std::vector<RetrievalCandidate> candidates;  // top-K, descending score; ties -> lower template id first
  std::vector<float> template_scores;          // [num_templates] sum of kept max-sims / G^2
  std::vector<uint8_t> query_mask;             // [G^2] the query patch mask used
  int num_valid_query_patches = 0;
};

// The per-template reductions of the similarity matrix (exposed for tests).
struct SimilarityReductions {
  // [N][G^2] each: query->template max/argmax (over template patches s), template->query max/argmax (over t).
  std::vector<float> score_q, score_t;
  std::vector<int> idx_q, idx_t;
};

// The keep rules (cycle consistency, mask_nz quirk, score, top-K) from the reductions; shared by both
// implementations. template_masks: [N][G^2], query_mask: [G^2].
LocalSimilarityReport FinishLocalSimilarity(const SimilarityReductions& red, const std::vector<uint8_t>& query_mask,
                                            const std::vector<uint8_t>& template_masks, int num_templates,
                                            const LocalSimilarityOptions& options);

// Dense reference form (all similarities). query: 1 map; templates: N maps, same channels and grid;
// template_masks [N][G^2] 0/1; query_mask [G^2] 0/1.
LocalSimilarityReport LocalSimilarityNaive(const FeatureMapsView& templates, const std::vector<uint8_t>& template_masks,
                                           const FeatureMapsView& query, const std::vector<uint8_t>& query_mask,
                                           const LocalSimilarityOptions& options = {});

// One object's templates, prepared once: L2-normalised valid patches gathered patch-major [total_valid, D].
class TemplateIndex {
 public:
  TemplateIndex() = default;
  // templates [N, D, G, G] float32; template_masks [N][G^2] 0/1. Throws on shape mismatch.
  TemplateIndex(const FeatureMapsView& templates, const std::vector<uint8_t>& template_masks,
               const LocalSimilarityOptions& options = {});

  int num_templates() const { return num_templates_; }
  int channels() const { return channels_; }
  int64_t total_valid() const { return static_cast<int64_t>(patch_index_.size()); }
  const LocalSimilarityOptions& options() const { return options_; }
  const std::vector<uint8_t>& masks() const { return masks_; }
  // Whether the searches run in bf16 (options.bf16 and a CPU whose oneDNN has a bf16 matmul).
  bool uses_bf16() const { return !features_bf16_.empty(); }
  // The valid template patches (for scores of other forms, cell_aligned_similarity.h): row r of
  // unit_features() [total_valid, D] (null when only the bf16 copy is kept) is patch patch_index()[r] of the
  // template n with offsets()[n] <= r < offsets()[n + 1].
  const float* unit_features() const { return features_.empty() ? nullptr : features_.data(); }
  const std::vector<int>& patch_index() const { return patch_index_; }
  const std::vector<int64_t>& offsets() const { return offsets_; }

  // One detection: query [1, D, G, G], query_mask [G^2].
  LocalSimilarityReport Search(const FeatureMapsView& query, const std::vector<uint8_t>& query_mask) const;
  // Several detections of this object in one GEMM: queries [B, D, G, G], query_masks[b] [G^2].
  std::vector<LocalSimilarityReport> SearchBatch(const FeatureMapsView& queries,
                                                 const std::vector<std::vector<uint8_t>>& query_masks) const;

 private:
  LocalSimilarityOptions options_;
  int num_templates_ = 0, channels_ = 0;
  std::vector<uint8_t> masks_;          // [N][G^2]
  std::vector<float> features_;         // [total_valid][D], unit norm (empty when the bf16 copy is used)
  std::vector<uint16_t> features_bf16_; // options_.bf16: the same in bfloat16, then kBf16ColumnStep zero rows
  static constexpr int64_t kBf16RowStep = 16, kBf16ColumnStep = 256;  // bf16 GEMM shapes padded to these
  std::vector<int> patch_index_;        // [total_valid] template patch index s
  std::vector<int64_t> offsets_;        // [N + 1] first row of each template
};

// The OpenBLAS kernel in use (openblas_get_corename()): the BLAS of LibTorch's fp32 layers (the retrieval itself
// uses oneDNN). On this VM OpenBLAS 0.3.21 DYNAMIC_ARCH does not
// recognise the CPU and falls back to "Prescott" (SSE3): sgemm runs ~10x slower (27 vs 250 GFLOP/s on 2
// cores) than with the environment variable OPENBLAS_CORETYPE=SkylakeX, which is read when the library is
// loaded (setenv() inside main() is too late; set it outside or re-exec).
std::string BlasCoreName();
// Logs the kernel (INFO), or a WARNING naming OPENBLAS_CORETYPE when it is a generic fallback. The first
// TemplateIndex built in a process calls it once.
void LogBlasCore();

}  // namespace gigapose
