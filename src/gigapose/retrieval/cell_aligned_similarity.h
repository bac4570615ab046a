#pragma once

// A position-aware template score (not in the reference): the angle search's scoring with
// PoseEstimatorOptions::angle_search_scoring "cell" (pipeline/pose_estimator.h).
//
// The reference's similarity (local_similarity.h) takes, for each query patch, the best cosine over all of a
// template's patches, wherever they lie: it does not see where on the crop a feature is. Rotated copies of a
// template whose features are alike at every angle then score alike, and a search among them for the query's
// in-plane angle has only the features' own sensitivity to the angle to go by. This score compares each cell with
// the same cell of the template: for a query and a template crop cut the same way (both centred on their
// object, scaled to its box), a wrong angle puts other parts of the object in the cells.
//
// Score of template n (query q, template t: unit feature vectors; Q, T: the valid cells of each mask):
//   2 * sum over c in Q and T of max(0, <q_c, t_c>) / (|Q| + |T|)
// 1 for the same features on the same mask; a template covering cells that the query does not (or the other
// way) scores lower as if those cells matched with cosine 0. Torch-free.

#include <cstdint>
#include <vector>

#include "gigapose/retrieval/local_similarity.h"

namespace gigapose {

// Scores [index.num_templates()] of one query [1, D, G, G] with mask query_mask [G^2] (0/1) against the index's
// templates, as above. Throws when the index holds bf16 features only (LocalSimilarityOptions::bf16), or when the
// query's channels, grid or mask size do not match the index.
std::vector<float> CellAlignedScores(const TemplateIndex& index, const FeatureMapsView& query,
                                     const std::vector<uint8_t>& query_mask);

}  // namespace gigapose
