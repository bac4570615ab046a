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
  // With other views only (AngleCopies::other_views; the pairs' TrainingPair::other_views, M per pair): each other
  // view turned by copy 0's angle plus j steps, for the A steps j of OtherViewSteps (by default every angle of the
  // search but copy 0's), as candidates of the loss's hardest negative per view (the trainer keeps the one its F_ae scores highest).
  // A candidate that looks like copy 0 (a symmetric object's other view: LooksAlike) has no object cell, so that
  // it is never picked over one that does and is left out of the loss.
  torch::Tensor other_view_images;  // B*M*A x 3 x 224 x 224, pair-major, then view, then angle
  torch::Tensor other_view_angles;  // B x M x A float64, radians
  torch::Tensor other_view_cells;   // B x M x A x g*g bool
};
// Which angle copies CollateBatch adds (LossOptions::angle_rank_copies, _step_deg, _grid).
struct AngleCopies {
  int count = 0;             // K per pair (0 = none)
  double step_deg = 22.5;
  int grid = 12;
  bool other_views = false;  // add the pairs' other views as candidates (needs count > 0 and the same M per pair)
  // Candidate angles per other view: 0 = all the search's angles but copy 0's (A = 360 / step - 1); else A = that
  // many, spread evenly over them from one step above copy 0's to one step below (OtherViewSteps).
  int other_view_angles = 0;
};

// The steps j (the candidate is turned by copy 0's angle + j steps) of AngleCopies::other_view_angles: 1 .. S-1
// for S = 360 / step_deg steps when it is 0 or >= S-1, else round(1 + i (S-2) / (A-1)) for i = 0 .. A-1 (A >= 2).
std::vector<int> OtherViewSteps(const AngleCopies& copies);

// Whether two 224 x 224 crops (masked RGB CV_8UC3, mask CV_8U > 0 = object) show the same picture: mask IoU >= 0.85
// and a mean absolute RGB difference over the union of the masks <= 20 (of 255). A symmetric object's other view,
// turned, can look like the pair's own template; the angle-ranking loss must not rank it below.
bool LooksAlike(const cv::Mat& rgb_a, const cv::Mat& mask_a, const cv::Mat& rgb_b, const cv::Mat& mask_b);
TrainingBatch CollateBatch(const std::vector<TrainingPair>& pairs, bool rotated_templates = false,
                           const AngleCopies& angle_copies = AngleCopies());

}  // namespace gigapose
