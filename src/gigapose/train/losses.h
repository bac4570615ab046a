#pragma once

// GigaPose training losses (docs/REFERENCE.md §9.5; src/models/loss.py and
// src/models/gigaPose.py l.146-314; the logged metric geodesic_distance and cosSin from
// src/lib3d/torch.py). LibTorch header (train layer).
//
// Conventions: "template" = src (rendered), "query" = tar (real image crop). Every tensor is float32
// or float64 on any device; losses are returned as 0-d tensors with gradient.

#include <cstdint>

#include <torch/torch.h>

namespace gigapose {

struct LossOptions {
  double tau = 0.1;                  // InfoNCE temperature (configs/model/large.yaml InfoNCE(tau=0.1))
  double scale_clamp_min = 1e-6;     // ScaleLoss: log(clamp(pred, min)) (loss.py ScaleLoss(log=True))
  double inplane_eps = 1e-6;         // InplaneLoss: acos(clamp(dot, -1 + eps, 1 - eps))
  bool inplane_normalize = false;    // InplaneLoss(normalize=False): the network already L2-normalises
  int64_t warmup_steps = 200;        // global_step < warmup_steps: MSE losses instead (gigaPose.py)
  // Not in the reference (0 = off): weight of InplaneNormPenalty on the raw tanh (cos, sin). The training loss
  // sees only the normalised direction, so nothing holds the raw output's length; with Adam's noise-driven
  // steps both tanh units can drift into saturation at (+-1, +-1), where every gradient is 0 and the head
  // predicts one constant angle for ever (the first gigapose-lite run, docs/MODEL.md). Inference uses the raw
  // output, and its length multiplies the 2D scale (reference §7), so length 1 is also what inference assumes.
  double inplane_norm_weight = 0.0;
  // Not in the reference (0 = off): weight of a second InfoNCE, between each template crop and a copy of it
  // rotated in-plane by a random angle (rotated_crop.h: the exact patch correspondences), over the batch's
  // patches. The reference's pairs already rotate the query uniformly, but its InfoNCE did not make this
  // model's F_ae invariant (docs/MODEL.md); this term asks for the invariance directly, on the templates'
  // own renders.
  double rotation_weight = 0.0;
  // Not in the reference (0 = off): weight of AngleRankLoss. The angle search (PoseEstimatorOptions::
  // angle_search) picks the in-plane angle whose rotated template the query's coarse F_ae cells match best; it
  // misses when a template rotated by another angle scores higher (docs/MODEL.md "Session 15"). This term ranks,
  // for each pair, its template rotated to the GT angle above copies rotated `angle_rank_step_deg` either side of
  // it and copies at random angles farther away.
  double angle_rank_weight = 0.0;
  double angle_rank_tau = 0.05;         // softmax temperature over a pair's copy scores (scores are in [-1, 1])
  int angle_rank_copies = 4;            // copies per pair: GT, +step, -step, then random angles >= 2 steps off
  double angle_rank_step_deg = 22.5;    // the search's step (360 / angle_search)
  int angle_rank_grid = 12;             // the search's cells (PoseEstimatorOptions::angle_search_grid)
  // With sampler.other_views: the candidate angles per other view, of which the loss keeps the one F_ae scores
  // highest (AngleCopies::other_view_angles; 0 = all 15 of the search's other angles).
  int angle_rank_other_view_angles = 0;
  void Check() const;
};

// One-direction InfoNCE over all valid correspondences of a batch.
//   template_features, query_features: N x D (row i of each = one GT pair); both are L2-normalised here
//   (F.normalize, eps 1e-12), logits = template_n * query_n^T / tau (N x N), loss = mean cross-entropy with
//   labels (default: the diagonal 0..N-1). N must be >= 1.
torch::Tensor InfoNceLoss(const torch::Tensor& template_features, const torch::Tensor& query_features,
                          double tau = 0.1, const torch::Tensor& labels = torch::Tensor());

// mean((log(clamp(pred, clamp_min)) - log(gt))^2); pred, gt: N (linear relative scales, gt > 0).
torch::Tensor ScaleLoss(const torch::Tensor& pred_scale, const torch::Tensor& gt_scale, double clamp_min = 1e-6);

// Geodesic in-plane loss: mean(acos(clamp(sum(pred * gt, 1), -1 + eps, 1 - eps))); pred, gt: N x 2
// (cos, sin). With normalize, pred is L2-normalised first (the reference config does not: the network's
// forward already normalises).
torch::Tensor InplaneLoss(const torch::Tensor& pred_cos_sin, const torch::Tensor& gt_cos_sin, double eps = 1e-6,
                          bool normalize = false);

// The logged angle metric: mean(acos(clamp(sum(pred * gt, 1), -1, 1))) in radians; N x 2 each.
torch::Tensor InplaneGeodesicDistance(const torch::Tensor& pred_cos_sin, const torch::Tensor& gt_cos_sin);

// (cos a, sin a) of angles a (N, radians) -> N x 2.
torch::Tensor CosSin(const torch::Tensor& angles);

// mean((||raw_cos_sin_i|| - 1)^2); raw_cos_sin: N x 2, N >= 1 (LossOptions.inplane_norm_weight).
torch::Tensor InplaneNormPenalty(const torch::Tensor& raw_cos_sin);

// The angle-ranking loss (LossOptions::angle_rank_weight). Each pair's score for copy k is the angle search's
// image similarity without its threshold and cycle test: the mean, over the query's object cells, of the best
// cosine over copy k's object cells. Loss = mean over pairs of the cross-entropy of softmax(scores / tau) with
// copy 0 as the target.
//   query: B x D x g x g (L2-normalised over D), query_cells: B x g*g bool (object cells);
//   copies: B x K x D x g x g (normalised), copy_cells: B x K x g*g bool; K >= 2.
// A copy without an object cell is left out of its pair's softmax. Pairs without an object cell in the query or
// in copy 0, or with no other copy left, are left out; with none left the loss is 0.
struct AngleRankResult {
  torch::Tensor loss;     // scalar
  torch::Tensor scores;   // B x K (detached)
  double accuracy = 0;    // fraction of the used pairs whose copy 0 scores highest
  int64_t num_pairs = 0;  // pairs used
};
AngleRankResult AngleRankLoss(const torch::Tensor& query, const torch::Tensor& query_cells, const torch::Tensor& copies,
                              const torch::Tensor& copy_cells, double tau);

// The scores of AngleRankLoss alone (B x K float32; a copy without an object cell scores -2, below any other),
// for the same inputs. The trainer picks each other view's hardest angle with it (AngleCopies::other_views).
torch::Tensor AngleSearchScores(const torch::Tensor& query, const torch::Tensor& query_cells,
                                const torch::Tensor& copies, const torch::Tensor& copy_cells);

struct RegressionLosses {
  torch::Tensor scale;    // 0-d
  torch::Tensor inplane;  // 0-d
  bool warmup = false;    // true when the MSE warm-up rule was used
};

// The reference's regression terms for one step:
//   global_step < warmup_steps: scale = MSE(pred_scale, gt_scale) on raw (linear) values,
//                               inplane = MSE(pred_cos_sin, gt_cos_sin) (prediction as given, i.e. the
//                               network's normalised output);
//   otherwise: ScaleLoss (log MSE) and InplaneLoss (geodesic).
// pred_scale, gt_scale: N; pred_cos_sin, gt_cos_sin: N x 2.
RegressionLosses ComputeRegressionLosses(const torch::Tensor& pred_scale, const torch::Tensor& pred_cos_sin,
                                         const torch::Tensor& gt_scale, const torch::Tensor& gt_cos_sin,
                                         int64_t global_step, const LossOptions& options = LossOptions());

}  // namespace gigapose
