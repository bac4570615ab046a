#include "gigapose/train/losses.h"

#include "gigapose/util/check.h"

namespace gigapose {

void LossOptions::Check() const {
  GP_CHECK(tau > 0) << "LossOptions.tau must be > 0, got " << tau;
  GP_CHECK(scale_clamp_min > 0) << "LossOptions.scale_clamp_min must be > 0, got " << scale_clamp_min;
  GP_CHECK(inplane_eps >= 0 && inplane_eps < 1) << "LossOptions.inplane_eps must be in [0, 1), got " << inplane_eps;
  GP_CHECK(warmup_steps >= 0) << "LossOptions.warmup_steps must be >= 0, got " << warmup_steps;
  GP_CHECK(inplane_norm_weight >= 0) << "LossOptions.inplane_norm_weight must be >= 0, got " << inplane_norm_weight;
  GP_CHECK(rotation_weight >= 0) << "LossOptions.rotation_weight must be >= 0, got " << rotation_weight;
  GP_CHECK(angle_rank_weight >= 0) << "LossOptions.angle_rank_weight must be >= 0, got " << angle_rank_weight;
  GP_CHECK(angle_rank_tau > 0) << "LossOptions.angle_rank_tau must be > 0, got " << angle_rank_tau;
  GP_CHECK(angle_rank_other_view_angles >= 0 && angle_rank_other_view_angles != 1)
      << "LossOptions.angle_rank_other_view_angles must be 0 or >= 2, got " << angle_rank_other_view_angles;
  GP_CHECK(angle_rank_copies >= 2 && angle_rank_copies <= 16)
      << "LossOptions.angle_rank_copies must be in [2, 16], got " << angle_rank_copies;
  GP_CHECK(angle_rank_step_deg > 0 && angle_rank_step_deg * 2 < 180)
      << "LossOptions.angle_rank_step_deg must be in (0, 90) degrees, got " << angle_rank_step_deg;
  GP_CHECK(angle_rank_grid >= 4 && angle_rank_grid <= 16)
      << "LossOptions.angle_rank_grid must be in [4, 16], got " << angle_rank_grid;
}

namespace {

torch::Tensor L2Normalize(const torch::Tensor& x) {
  namespace F = torch::nn::functional;
  return F::normalize(x, F::NormalizeFuncOptions().p(2).dim(1).eps(1e-12));
}

void CheckPairs(const torch::Tensor& a, const torch::Tensor& b, int64_t cols, const char* what) {
  GP_CHECK(a.dim() == 2 && b.dim() == 2 && a.size(0) == b.size(0) && a.size(1) == b.size(1))
      << what << ": expected two N x D tensors of the same shape, got " << a.sizes() << " and " << b.sizes();
  if (cols > 0) {
    GP_CHECK(a.size(1) == cols) << what << ": expected N x " << cols << ", got " << a.sizes();
  }
}

}  // namespace

torch::Tensor InfoNceLoss(const torch::Tensor& template_features, const torch::Tensor& query_features, double tau,
                          const torch::Tensor& labels) {
  CheckPairs(template_features, query_features, -1, "InfoNceLoss");
  GP_CHECK(template_features.size(0) >= 1) << "InfoNceLoss: no valid correspondence in the batch";
  GP_CHECK(tau > 0) << "InfoNceLoss: tau must be > 0, got " << tau;
  const torch::Tensor logits = torch::matmul(L2Normalize(template_features), L2Normalize(query_features).t()) / tau;
  torch::Tensor target = labels;
  if (!target.defined()) {
    target = torch::arange(logits.size(0), torch::TensorOptions().dtype(torch::kInt64).device(logits.device()));
  }
  GP_CHECK(target.dim() == 1 && target.size(0) == logits.size(0))
      << "InfoNceLoss: labels must have N = " << logits.size(0) << " entries, got " << target.sizes();
  return torch::nn::functional::cross_entropy(logits, target.to(torch::kInt64));
}

torch::Tensor ScaleLoss(const torch::Tensor& pred_scale, const torch::Tensor& gt_scale, double clamp_min) {
  GP_CHECK(pred_scale.sizes() == gt_scale.sizes() && pred_scale.numel() >= 1)
      << "ScaleLoss: pred and gt must have the same non-empty shape, got " << pred_scale.sizes() << " and "
      << gt_scale.sizes();
  const torch::Tensor diff = torch::log(torch::clamp_min(pred_scale, clamp_min)) - torch::log(gt_scale);
  return (diff * diff).mean();
}

torch::Tensor InplaneLoss(const torch::Tensor& pred_cos_sin, const torch::Tensor& gt_cos_sin, double eps,
                          bool normalize) {
  CheckPairs(pred_cos_sin, gt_cos_sin, 2, "InplaneLoss");
  const torch::Tensor pred = normalize ? L2Normalize(pred_cos_sin) : pred_cos_sin;
  const torch::Tensor dot = (pred * gt_cos_sin).sum(1);
  return torch::acos(torch::clamp(dot, -1.0 + eps, 1.0 - eps)).mean();
}

torch::Tensor InplaneNormPenalty(const torch::Tensor& raw_cos_sin) {
  GP_CHECK(raw_cos_sin.dim() == 2 && raw_cos_sin.size(1) == 2 && raw_cos_sin.size(0) >= 1)
      << "InplaneNormPenalty: expected N x 2 with N >= 1, got " << raw_cos_sin.sizes();
  const torch::Tensor excess = raw_cos_sin.norm(2, 1) - 1.0;
  return (excess * excess).mean();
}

torch::Tensor InplaneGeodesicDistance(const torch::Tensor& pred_cos_sin, const torch::Tensor& gt_cos_sin) {
  CheckPairs(pred_cos_sin, gt_cos_sin, 2, "InplaneGeodesicDistance");
  return torch::acos(torch::clamp((pred_cos_sin * gt_cos_sin).sum(1), -1.0, 1.0)).mean();
}

torch::Tensor CosSin(const torch::Tensor& angles) {
  GP_CHECK(angles.dim() == 1) << "CosSin: expected N angles, got " << angles.sizes();
  return torch::stack({torch::cos(angles), torch::sin(angles)}, 1);
}

RegressionLosses ComputeRegressionLosses(const torch::Tensor& pred_scale, const torch::Tensor& pred_cos_sin,
                                         const torch::Tensor& gt_scale, const torch::Tensor& gt_cos_sin,
                                         int64_t global_step, const LossOptions& options) {
  options.Check();
  RegressionLosses out;
  out.warmup = global_step < options.warmup_steps;
  if (out.warmup) {
    GP_CHECK(pred_scale.sizes() == gt_scale.sizes()) << "ComputeRegressionLosses: scale shapes differ, "
                                                     << pred_scale.sizes() << " vs " << gt_scale.sizes();
    CheckPairs(pred_cos_sin, gt_cos_sin, 2, "ComputeRegressionLosses");
    out.scale = torch::mse_loss(pred_scale, gt_scale);
    out.inplane = torch::mse_loss(pred_cos_sin, gt_cos_sin);
  } else {
    out.scale = ScaleLoss(pred_scale, gt_scale, options.scale_clamp_min);
    out.inplane = InplaneLoss(pred_cos_sin, gt_cos_sin, options.inplane_eps, options.inplane_normalize);
  }
  return out;
}

torch::Tensor AngleSearchScores(const torch::Tensor& query, const torch::Tensor& query_cells,
                                const torch::Tensor& copies, const torch::Tensor& copy_cells) {
  GP_CHECK(query.dim() == 4 && copies.dim() == 5) << "AngleRankLoss: query must be B x D x g x g and copies "
                                                  << "B x K x D x g x g, got " << query.sizes() << " and "
                                                  << copies.sizes();
  const int64_t b = query.size(0), d = query.size(1), cells = query.size(2) * query.size(3), k = copies.size(1);
  GP_CHECK(copies.size(0) == b && copies.size(2) == d && copies.size(3) * copies.size(4) == cells && k >= 1)
      << "AngleRankLoss: copies " << copies.sizes() << " do not fit the query " << query.sizes();
  GP_CHECK(query_cells.sizes() == torch::IntArrayRef({b, cells}) &&
           copy_cells.sizes() == torch::IntArrayRef({b, k, cells}))
      << "AngleRankLoss: cell masks " << query_cells.sizes() << ", " << copy_cells.sizes() << " do not fit";
  const torch::Tensor q = query.reshape({b, d, cells}).to(torch::kFloat32);                  // B x D x P
  const torch::Tensor c = copies.reshape({b, k, d, cells}).to(torch::kFloat32);              // B x K x D x P
  const torch::Tensor sim = torch::einsum("bdp,bkdq->bkpq", {q, c});                         // B x K x P x P
  const torch::Tensor copy_mask = copy_cells.to(torch::kBool).unsqueeze(2);                  // B x K x 1 x P
  const torch::Tensor best = sim.masked_fill(copy_mask.logical_not(), -2.0).amax(3);         // B x K x P
  const torch::Tensor query_mask = query_cells.to(torch::kFloat32).unsqueeze(1);             // B x 1 x P
  const torch::Tensor count = query_mask.sum(2);                                             // B x 1
  const torch::Tensor scores = (best * query_mask).sum(2) / count.clamp_min(1);              // B x K
  return scores.masked_fill(copy_cells.to(torch::kBool).any(2).logical_not(), -2.0);
}

AngleRankResult AngleRankLoss(const torch::Tensor& query, const torch::Tensor& query_cells, const torch::Tensor& copies,
                              const torch::Tensor& copy_cells, double tau) {
  GP_CHECK(copies.dim() == 5 && copies.size(1) >= 2) << "AngleRankLoss: copies must be B x K x D x g x g with K >= 2, "
                                                     << "got " << copies.sizes();
  GP_CHECK(tau > 0) << "AngleRankLoss: tau must be > 0, got " << tau;
  const torch::Tensor scores = AngleSearchScores(query, query_cells, copies, copy_cells);  // B x K
  const torch::Tensor has_cells = copy_cells.to(torch::kBool).any(2);                       // B x K
  const torch::Tensor used = query_cells.to(torch::kBool).any(1)
                                 .logical_and(has_cells.select(1, 0))
                                 .logical_and(has_cells.slice(1, 1).any(1));
  AngleRankResult out;
  out.scores = scores.detach();
  out.num_pairs = used.sum().item<int64_t>();
  if (out.num_pairs == 0) {
    out.loss = scores.sum() * 0;
    return out;
  }
  // Copies without a cell: a logit far below any other (scores lie in [-1, 1]), so that softmax leaves them out.
  const torch::Tensor logits = (scores / tau).masked_fill(has_cells.logical_not(), -1e4).index({used});
  out.loss = torch::nn::functional::cross_entropy(logits, torch::zeros({out.num_pairs}, torch::kInt64));
  out.accuracy = logits.detach().argmax(1).eq(0).to(torch::kFloat64).mean().item<double>();
  return out;
}

}  // namespace gigapose
