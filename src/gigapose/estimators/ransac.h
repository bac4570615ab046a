#pragma once

// 2D similarity RANSAC between template-crop and query-crop patch correspondences
// (docs/REFERENCE.md §7; src/models/ransac.py::RANSAC.forward / forward_).
//
// Frames: "template crop" and "query crop" are the 224 x 224 crops; a patch (x, y) (integer patch units,
// column/row on the 16 x 16 grid; geometry/patch_grid.h) becomes the pixel (x, y) * patch_size, the top-left
// corner of the patch (the reference comments out the + patch_size / 2 centre offset). The estimated M is
// query_crop_from_template_crop: [[a, -b, tx], [b, a, ty], [0, 0, 1]] acting on pixels.
//
// Methods:
//   * kOneCorrespondence (default, the reference): every correspondence i is one hypothesis, built
//     from its raw predicted (cos, sin) and relScale: A_i = relScale_i [[c, -s], [s, c]], t_i = tar_i - A_i src_i.
//     Inliers are the OTHER correspondences j != i with |tar_j - M_i src_j| <= pixel_threshold (inclusive).
//     Exhaustive (no random sampling); the winner is the first hypothesis with the largest count.
//     Arithmetic in float32 in the reference's order so that M matches PyTorch to rounding.
//   * kTwoCorrespondenceKabsch (paper ablation, off by default): a hypothesis per unordered pair {i, j}
//     (i < j, all pairs when N (N - 1) / 2 <= max_pair_hypotheses, else max_pair_hypotheses pairs drawn
//     uniformly without repetition by a std::mt19937 seeded with `seed`, visited in (i, j) lexicographic
//     order), the similarity mapping src_i -> tar_i and src_j -> tar_j exactly (2D Kabsch/Umeyama with scale);
//     the predicted scale/rotation are not used. Inliers: the other correspondences k not in {i, j} within
//     pixel_threshold. The first maximal pair wins; if refine_two_correspondence, M is re-fitted by least
//     squares (Umeyama) on the pair and its inliers. Pairs with coincident template points are skipped.
// Torch-free.

#include <Eigen/Core>

#include "gigapose/geometry/patch_grid.h"
#include <string>
#include <vector>

namespace gigapose {

enum class CorrespondenceMethod {
  kOneCorrespondence,         // the reference: one correspondence + predicted scale / in-plane rotation
  kTwoCorrespondenceKabsch,   // ablation: two correspondences, 2D similarity fit
};  // (the 3D-to-2D PnP ablation is not a 2D similarity: CoarsePoseOptions::method, coarse_pose.h)

struct RansacOptions {
  double pixel_threshold = 14;      // inlier radius in crop pixels, inclusive (ObjectPoseRecovery pixel_threshold=14)
  int patch_size = 14;              // patch -> pixel factor (RANSAC patch_size=14)
  int num_patches = 256;            // candidate score divisor (gigaPose.py: inliers / 256)
  CorrespondenceMethod method = CorrespondenceMethod::kOneCorrespondence;
  int max_pair_hypotheses = 40000;  // kTwoCorrespondenceKabsch: exhaustive up to this many pairs, else sampled
  unsigned seed = 0;                // kTwoCorrespondenceKabsch sampling seed
  bool refine_two_correspondence = true;  // kTwoCorrespondenceKabsch: least-squares refit on the inliers
  // Improvement over the reference (off = the reference): for kOneCorrespondence, replace the winner's
  // translation (fixed by its single correspondence, so off by up to half a patch in each crop) by the
  // least-squares one over the winner and its inliers, keeping its predicted scale and rotation. The inlier
  // count (the score) is unchanged. Measured in docs/BENCHMARKS.md "Geometric chain (oracle)".
  bool refine_translation = false;
  void Check() const;               // throws gigapose::Error naming the bad field
};

struct RansacReport {
  Eigen::Matrix3d query_crop_from_template_crop = Eigen::Matrix3d::Identity();  // the reference's M
  int num_valid = 0;             // N: the correspondences given
  int num_inliers = 0;           // inliers of the best hypothesis (excluding the hypothesis itself)
  int best_hypothesis = -1;      // index of the winning correspondence (first of the pair for Kabsch); -1 if none
  bool failed = false;           // best count == 0 (N = 0 -> false, N = 1 -> true)
  std::string reason;            // why it failed / edge case, empty otherwise
  std::vector<int> inliers;      // indices of the inliers into the correspondences, ascending
  double score(int num_patches = 256) const { return static_cast<float>(num_inliers) / num_patches; }
};

// `matches` in the reference's slot order (ascending query patch); their scale / cos / sin are the hypotheses.
RansacReport EstimateSimilarityRansac(const std::vector<PatchMatch>& matches, const RansacOptions& options = {});

// The 2D similarity (a, b, tx, ty) minimising sum |tar - M src|^2 (Umeyama with scale; exact for 2 points).
// Returns false if the template points are all coincident.
bool FitSimilarity2d(const std::vector<Eigen::Vector2d>& src, const std::vector<Eigen::Vector2d>& tar,
                     Eigen::Matrix3d* query_from_template);

// Candidate order by descending score (inliers / num_patches). torch.argsort is not stable; this port is:
// equal scores keep their retrieval rank. Returns the permutation (new position -> old index).
std::vector<int> OrderCandidatesByScore(const std::vector<RansacReport>& reports);

}  // namespace gigapose
