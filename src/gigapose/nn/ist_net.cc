#include "gigapose/nn/ist_net.h"

#include "gigapose/util/check.h"

namespace gigapose {

namespace F = torch::nn::functional;
namespace nn = torch::nn;

namespace {

nn::Conv2d Conv(int64_t in, int64_t out, int64_t k, int64_t stride, int64_t pad) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).bias(false));
}

nn::BatchNorm2d Bn(int64_t c, double eps) { return nn::BatchNorm2d(nn::BatchNormOptions(c).eps(eps)); }

}  // namespace

BasicBlockImpl::BasicBlockImpl(int64_t in_planes, int64_t planes, int64_t stride, double bn_eps) {
  conv1_ = register_module("conv1", Conv(in_planes, planes, 3, stride, 1));
  conv2_ = register_module("conv2", Conv(planes, planes, 3, 1, 1));
  bn1_ = register_module("bn1", Bn(planes, bn_eps));
  bn2_ = register_module("bn2", Bn(planes, bn_eps));
  if (stride != 1) {
    downsample_ = register_module("downsample", nn::Sequential(Conv(in_planes, planes, 1, stride, 0), Bn(planes, bn_eps)));
  }
}

torch::Tensor BasicBlockImpl::forward(const torch::Tensor& x) {
  torch::Tensor y = torch::relu(bn1_(conv1_(x)));
  y = bn2_(conv2_(y));
  const torch::Tensor shortcut = downsample_ ? downsample_->forward(x) : x;
  return torch::relu(shortcut + y);
}

IstBackboneImpl::IstBackboneImpl(const IstNetArchitecture& arch) : arch_(arch) {
  arch_.Check();
  conv1_ = register_module("conv1", Conv(arch_.input_dim, arch_.initial_dim, 7, 2, 3));
  bn1_ = register_module("bn1", Bn(arch_.initial_dim, arch_.bn_eps));
  const int64_t strides[4] = {1, 2, 2, 2};
  nn::Sequential* layers[4] = {&layer1_, &layer2_, &layer3_, &layer4_};
  int64_t in = arch_.initial_dim;
  for (int i = 0; i < 4; ++i) {
    const int64_t dim = arch_.block_dims[i];
    *layers[i] = register_module("layer" + std::to_string(i + 1),
                                 nn::Sequential(BasicBlock(in, dim, strides[i], arch_.bn_eps),
                                                BasicBlock(dim, dim, 1, arch_.bn_eps)));
    in = dim;
  }
  outconv_ = register_module("layer4_outconv", Conv(arch_.block_dims[3], arch_.descriptor_size, 1, 1, 0));
}

IstBackboneOutputs IstBackboneImpl::Forward(const torch::Tensor& images, bool intermediates, int input_size) {
  GP_CHECK(images.dim() == 4 && images.size(1) == arch_.input_dim)
      << "ISTNet input must be B x " << arch_.input_dim << " x H x W, got " << images.sizes();
  IstBackboneOutputs out;
  // The reference's "dirty fix for (224, 224) input": bilinear resize to input_size, align_corners True.
  const int64_t size = input_size > 0 ? input_size : arch_.input_size;
  const torch::Tensor x = F::interpolate(images, F::InterpolateFuncOptions()
                                                     .size(std::vector<int64_t>{size, size})
                                                     .mode(torch::kBilinear)
                                                     .align_corners(true));
  torch::Tensor y = torch::relu(bn1_(conv1_(x)));
  y = layer1_->forward(y);
  const torch::Tensor l2 = layer2_->forward(y);
  const torch::Tensor l3 = layer3_->forward(l2);
  const torch::Tensor l4 = layer4_->forward(l3);
  out.features = outconv_(l4);
  if (intermediates) {
    out.input_resized = x;
    out.layer2_out = l2;
    out.layer3_out = l3;
    out.layer4_out = l4;
  }
  return out;
}

RegressorImpl::RegressorImpl(const IstNetArchitecture& a) : use_tanh_(a.use_tanh_act) {
  const int64_t d2 = 2 * a.descriptor_size, h2 = 2 * a.hidden_dim, h = a.hidden_dim;
  auto head = [&](int64_t out) {
    return nn::Sequential(nn::Linear(d2, h2), nn::ReLU(), nn::Linear(h2, h), nn::ReLU(), nn::Linear(h, out));
  };
  scale_predictor_ = register_module("scale_predictor", head(1));
  inplane_predictor_ = register_module("inplane_predictor", head(2));
}

RegressorOutput RegressorImpl::forward(const torch::Tensor& input, bool normalize) {
  RegressorOutput out;
  out.scale = scale_predictor_->forward(input).squeeze(-1);
  out.cos_sin = inplane_predictor_->forward(input);
  if (use_tanh_) out.cos_sin = torch::tanh(out.cos_sin);
  out.cos_sin_raw = out.cos_sin;
  if (normalize) out.cos_sin = F::normalize(out.cos_sin, F::NormalizeFuncOptions().dim(1));
  return out;
}

IstNetImpl::IstNetImpl(const IstNetArchitecture& arch) : arch_(arch) {
  backbone = register_module("backbone", IstBackbone(arch_));
  regressor = register_module("regressor", Regressor(arch_));
}

torch::Tensor IstNetImpl::GatherPairs(const torch::Tensor& src_feat, const torch::Tensor& tar_feat,
                                      const torch::Tensor& src_pts, const torch::Tensor& tar_pts,
                                      torch::Tensor* valid) {
  GP_CHECK(src_feat.dim() == 4 && src_feat.sizes() == tar_feat.sizes())
      << "ISTNet features must be two equal B x C x h x w tensors, got " << src_feat.sizes() << " and "
      << tar_feat.sizes();
  const int64_t b = src_feat.size(0), c = src_feat.size(1), h = src_feat.size(2), w = src_feat.size(3);
  GP_CHECK(src_pts.dim() == 3 && src_pts.size(0) == b && src_pts.size(2) == 2 && src_pts.sizes() == tar_pts.sizes())
      << "ISTNet points must be two equal B x N x 2 tensors (B = " << b << "), got " << src_pts.sizes() << " and "
      << tar_pts.sizes();
  const torch::Tensor sp = src_pts.to(torch::kLong), tp = tar_pts.to(torch::kLong);
  *valid = (sp >= 0).all(-1).logical_and((tp >= 0).all(-1));  // B x N
  auto in_grid = [&](const torch::Tensor& p) {
    return (p.select(-1, 0) < w).logical_and(p.select(-1, 1) < h).logical_or(valid->logical_not()).all().item<bool>();
  };
  GP_CHECK(in_grid(sp) && in_grid(tp)) << "ISTNet patch points outside the " << w << "x" << h << " feature grid";
  const int64_t n = sp.size(1);
  // Flat index y * w + x per slot (empty slots clamped to 0 and dropped after the lookup, as batch.py).
  auto lookup = [&](const torch::Tensor& feat, const torch::Tensor& p) {
    const torch::Tensor idx = (p.select(-1, 1) * w + p.select(-1, 0)).clamp_min(0);        // B x N
    const torch::Tensor flat = feat.reshape({b, c, h * w});                                 // B x C x hw
    return flat.gather(2, idx.unsqueeze(1).expand({b, c, n})).transpose(1, 2);              // B x N x C
  };
  const torch::Tensor pairs = torch::cat({lookup(tar_feat, tp), lookup(src_feat, sp)}, -1);  // B x N x 2C
  return pairs.index({*valid});                                                              // V x 2C
}

IstForwardOutput IstNetImpl::Forward(const torch::Tensor& src_images, const torch::Tensor& tar_images,
                                     const torch::Tensor& src_pts, const torch::Tensor& tar_pts) {
  const torch::Tensor src_feat = backbone->forward(src_images);
  const torch::Tensor tar_feat = backbone->forward(tar_images);
  torch::Tensor valid;
  IstForwardOutput out;
  out.regressor_input = GatherPairs(src_feat, tar_feat, src_pts, tar_pts, &valid);
  const RegressorOutput r = regressor->forward(out.regressor_input, arch_.normalize_output);
  out.scale = r.scale;
  out.cos_sin = r.cos_sin;
  out.cos_sin_raw = r.cos_sin_raw;
  return out;
}

IstInferenceOutput IstNetImpl::Inference(const torch::Tensor& src_feat, const torch::Tensor& tar_feat,
                                         const torch::Tensor& src_pts, const torch::Tensor& tar_pts) {
  torch::Tensor valid;
  const torch::Tensor input = GatherPairs(src_feat, tar_feat, src_pts, tar_pts, &valid);
  const RegressorOutput r = regressor->forward(input, false);
  const int64_t b = src_pts.size(0), n = src_pts.size(1);
  IstInferenceOutput out;
  out.scale = torch::full({b, n}, -1000.0, r.scale.options());
  out.cos_sin = torch::full({b, n, 2}, -1000.0, r.cos_sin.options());
  out.scale.index_put_({valid}, r.scale);
  out.cos_sin.index_put_({valid}, r.cos_sin);
  return out;
}

void IstNetImpl::InitRandom() {
  torch::NoGradGuard no_grad;
  for (auto& item : named_modules()) {
    if (auto* conv = item.value()->as<nn::Conv2d>()) {
      nn::init::kaiming_normal_(conv->weight, 0.0, torch::kFanIn, torch::kReLU);
      if (conv->bias.defined()) conv->bias.zero_();
    } else if (auto* linear = item.value()->as<nn::Linear>()) {
      nn::init::kaiming_normal_(linear->weight, 0.0, torch::kFanIn, torch::kReLU);
      linear->bias.zero_();
    } else if (auto* bn = item.value()->as<nn::BatchNorm2d>()) {
      bn->weight.fill_(1.0);
      bn->bias.zero_();
      bn->running_mean.zero_();
      bn->running_var.fill_(1.0);
    }
  }
}

}  // namespace gigapose
