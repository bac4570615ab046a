#include "gigapose/retrieval/cell_aligned_similarity.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Core>

#include "gigapose/util/check.h"

namespace gigapose {

std::vector<float> CellAlignedScores(const TemplateIndex& index, const FeatureMapsView& query,
                                     const std::vector<uint8_t>& query_mask) {
  GP_CHECK(!index.uses_bf16()) << "CellAlignedScores needs an index of float32 features (bf16 off)";
  const int N = index.num_templates(), D = index.channels(), G = index.options().grid(), P = G * G;
  GP_CHECK(query.data != nullptr && query.num_maps == 1 && query.channels == D && query.grid == G)
      << "CellAlignedScores: the query must be 1 x " << D << " x " << G << " x " << G << ", got " << query.num_maps
      << " x " << query.channels << " x " << query.grid << " x " << query.grid;
  GP_CHECK(static_cast<int>(query_mask.size()) == P)
      << "CellAlignedScores: the query mask has " << query_mask.size() << " cells, expected " << P;
  // The valid query cells' unit vectors, one column per cell: [D, P] (zero for the other cells).
  Eigen::MatrixXf q = Eigen::MatrixXf::Zero(D, P);
  int valid_query = 0;
  for (int p = 0; p < P; ++p) {
    if (!query_mask[p]) continue;
    ++valid_query;
    for (int c = 0; c < D; ++c) q(c, p) = query.data[static_cast<int64_t>(c) * P + p];
    const float norm = q.col(p).norm();
    if (norm > 0) q.col(p) /= norm;
  }
  std::vector<float> scores(N, 0.f);
  const float* features = index.unit_features();
  const std::vector<int>& cells = index.patch_index();
  const std::vector<int64_t>& offsets = index.offsets();
  for (int n = 0; n < N; ++n) {
    double sum = 0;
    for (int64_t row = offsets[n]; row < offsets[n + 1]; ++row) {
      const int cell = cells[row];
      if (!query_mask[cell]) continue;
      const float cosine = q.col(cell).dot(Eigen::Map<const Eigen::VectorXf>(features + row * D, D));
      sum += std::max(0.f, cosine);
    }
    const int64_t cells_both = valid_query + (offsets[n + 1] - offsets[n]);
    scores[n] = cells_both > 0 ? static_cast<float>(2.0 * sum / static_cast<double>(cells_both)) : 0.f;
  }
  return scores;
}

}  // namespace gigapose
