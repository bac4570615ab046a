#pragma once

// A training batch: the pairs of pair_sampler.h collated into tensors, with the copies that the extra losses
// (LossOptions::rotation_weight, angle_rank_weight; not in the reference) compare the templates with.

#include <vector>

#include <torch/torch.h>

#include "gigapose/train/pair_sampler.h"

namespace gigapose {

// A collated batch: tensors on CPU, float32 CLIP-normalised images.
struct TrainingBatch {
  torch::Tensor template_images, query_images;  // B x 3 x 224 x 224
  torch::Tensor template_points, query_points;  // B x 256 x 2 int64 (x, y) patch coordinates, -1 = invalid
  torch::Tensor gt_scale, gt_inplane;           // B, B (radians)
  // With rotated_templates only (LossOptions::rotation_weight): each template crop rotated in-plane by an angle
  // drawn from its pair's seed (rotated_crop.h), and the patch pairs between the two, in the layout above
  // (slot = the rotated copy's patch index).
  torch::Tensor rotated_images;                      // B x 3 x 224 x 224
  torch::Tensor rotated_points, rotated_source_points;  // B x 256 x 2 int64: copy's cell, template's cell; -1
  // With angle copies only (LossOptions::angle_rank_weight): K copies of each template crop rotated in-plane
  // (rotated_crop.h), drawn from the pair's seed. Copy 0 is turned by the pair's GT in-plane angle plus an offset
  // within half a step (where the search's nearest angle lies), so that it looks like the query; copies 1 and 2
  // one step above and below copy 0; the others at random angles at least two steps from it.
  torch::Tensor angle_copy_images;  // B*K x 3 x 224 x 224, pair-major
  torch::Tensor angle_copy_angles;  // B x K float64, radians (the turn of each copy)
  torch::Tensor angle_copy_cells;   // B x K x g*g bool: the copy's object cells on the search's g x g grid
  torch::Tensor query_cells;        // B x g*g bool: the query's object cells on that grid
};
// Which angle copies CollateBatch adds (LossOptions::angle_rank_copies, _step_deg, _grid).
struct AngleCopies {
  int count = 0;          // K per pair (0 = none)
  double step_deg = 22.5;
  int grid = 12;
};
TrainingBatch CollateBatch(const std::vector<TrainingPair>& pairs, bool rotated_templates = false,
                           const AngleCopies& angle_copies = AngleCopies());

}  // namespace gigapose
