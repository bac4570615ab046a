#include "gigapose/nn/mobilenet_v2.h"

#include "gigapose/nn/preprocess.h"
#include "gigapose/util/check.h"

namespace gigapose {

namespace F = torch::nn::functional;
namespace nn = torch::nn;

namespace {

nn::Conv2d Conv(int64_t in, int64_t out, int64_t k, int64_t stride, int64_t pad, int64_t groups = 1) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).groups(groups).bias(false));
}

nn::BatchNorm2d Bn(int64_t c, double eps) { return nn::BatchNorm2d(nn::BatchNormOptions(c).eps(eps)); }

torch::Tensor Relu6(const torch::Tensor& x) { return torch::clamp(x, 0.0, 6.0); }

// Keras ZeroPadding2D(((0, 1), (0, 1))): one row at the bottom, one column at the right.
torch::Tensor PadBottomRight(const torch::Tensor& x) { return F::pad(x, F::PadFuncOptions({0, 1, 0, 1})); }

}  // namespace

MobileNetV2TrunkImpl::MobileNetV2TrunkImpl(double width_multiplier, int cut_block, double bn_eps)
    : blocks_(MobileNetV2Blocks(width_multiplier, cut_block)) {
  const int64_t stem = MobileNetV2StemChannels(width_multiplier);
  conv1_ = register_module("Conv1", Conv(3, stem, 3, 2, 0));
  bn_conv1_ = register_module("bn_Conv1", Bn(stem, bn_eps));
  for (const MobileNetV2Block& b : blocks_) {
    BlockModules m;
    const int64_t e = b.expanded_channels;
    if (b.has_expand) {
      m.expand = register_module(b.prefix + "expand", Conv(b.in_channels, e, 1, 1, 0));
      m.expand_bn = register_module(b.prefix + "expand_BN", Bn(e, bn_eps));
    }
    m.depthwise = register_module(b.prefix + "depthwise", Conv(e, e, 3, b.stride, b.stride == 1 ? 1 : 0, e));
    m.depthwise_bn = register_module(b.prefix + "depthwise_BN", Bn(e, bn_eps));
    m.project = register_module(b.prefix + "project", Conv(e, b.out_channels, 1, 1, 0));
    m.project_bn = register_module(b.prefix + "project_BN", Bn(b.out_channels, bn_eps));
    modules_.push_back(m);
  }
  train(is_training());
}

void MobileNetV2TrunkImpl::train(bool on) {
  nn::Module::train(on);
  for (auto& module : modules(/*include_self=*/false)) {
    if (module->as<nn::BatchNorm2d>()) module->eval();
  }
}

torch::Tensor MobileNetV2TrunkImpl::forward(const torch::Tensor& x, int last_block) {
  GP_CHECK(x.dim() == 4 && x.size(1) == 3) << "MobileNetV2 input must be B x 3 x H x W, got " << x.sizes();
  const int last = last_block < 0 ? static_cast<int>(blocks_.size()) - 1 : last_block;
  GP_CHECK(last < static_cast<int>(blocks_.size()))
      << "MobileNetV2: block " << last << " requested, the trunk ends at block " << blocks_.size() - 1;
  torch::Tensor y = Relu6(bn_conv1_(conv1_(PadBottomRight(x))));
  for (int i = 0; i <= last; ++i) {
    const MobileNetV2Block& b = blocks_[i];
    BlockModules& m = modules_[i];
    torch::Tensor z = b.has_expand ? Relu6(m.expand_bn(m.expand(y))) : y;
    if (b.stride == 2) z = PadBottomRight(z);
    z = Relu6(m.depthwise_bn(m.depthwise(z)));
    z = m.project_bn(m.project(z));
    y = b.residual ? y + z : z;
  }
  return y;
}

MobileNetV2AeImpl::MobileNetV2AeImpl(const AeNetArchitecture& arch) : arch_(arch) {
  arch_.Check();
  GP_CHECK(arch_.type == "mobilenet_v2") << "MobileNetV2AeImpl needs an architecture of type mobilenet_v2, got "
                                         << arch_.type;
  trunk_ = register_module("trunk", MobileNetV2Trunk(arch_.width_multiplier, arch_.cut_block, arch_.bn_eps));
  proj_ = register_module("proj", nn::Conv2d(nn::Conv2dOptions(trunk_->blocks().back().out_channels,
                                                               arch_.embed_dim, 1).bias(true)));
}

torch::Tensor MobileNetV2AeImpl::AeFeatures(const torch::Tensor& images) {
  GP_CHECK(images.dim() == 4 && images.size(1) == 3) << "F_ae input must be B x 3 x H x W, got " << images.sizes();
  const ClipNormalization clip;
  const auto options = torch::TensorOptions().dtype(images.dtype()).device(images.device());
  const torch::Tensor mean = torch::tensor({clip.mean[0], clip.mean[1], clip.mean[2]}).view({1, 3, 1, 1}).to(options);
  const torch::Tensor std = torch::tensor({clip.std[0], clip.std[1], clip.std[2]}).view({1, 3, 1, 1}).to(options);
  const torch::Tensor keras_input = (images * std + mean) * 2.0 - 1.0;  // CLIP -> [0, 1] -> [-1, 1]
  const torch::Tensor x = F::interpolate(keras_input, F::InterpolateFuncOptions()
                                                          .size(std::vector<int64_t>{arch_.input_size, arch_.input_size})
                                                          .mode(torch::kBilinear)
                                                          .align_corners(true));
  const torch::Tensor features = proj_(trunk_->forward(x)).to(torch::kFloat32);
  return F::normalize(features, F::NormalizeFuncOptions().dim(1)).contiguous();
}

void MobileNetV2AeImpl::InitRandom() {
  torch::NoGradGuard no_grad;
  for (auto& item : trunk_->named_modules()) {
    if (auto* conv = item.value()->as<nn::Conv2d>()) {
      torch::nn::init::xavier_uniform_(conv->weight);
    } else if (auto* bn = item.value()->as<nn::BatchNorm2d>()) {
      bn->weight.fill_(1.0);
      bn->bias.zero_();
      bn->running_mean.zero_();
      bn->running_var.fill_(1.0);
    }
  }
  const int64_t out = proj_->weight.size(0), in = proj_->weight.size(1);
  torch::Tensor w = torch::empty({out, in});
  torch::nn::init::orthogonal_(w);
  proj_->weight.copy_(w.view({out, in, 1, 1}));
  proj_->bias.zero_();
}

}  // namespace gigapose
