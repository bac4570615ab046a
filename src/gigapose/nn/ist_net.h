#pragma once

// F_ist: port of GigaPose's ISTNet (src/models/network/ist_net.py) with the modified ResNet backbone
// (src/models/network/resnet.py, class ResNet) and the Regressor heads; docs/REFERENCE.md §5.
// LibTorch header, nn layer only. Parameter names are the official ones (backbone.*, regressor.*), BN in
// eval mode (running statistics).
//
// Conventions: "src" = template, "tar" = query. Patch points are (x, y) = (column, row) on the 16x16 grid,
// -1 marks an empty slot. The regressor input is concat[query feature, template feature].

#include <vector>

#include <torch/torch.h>

#include "gigapose/nn/network_architecture.h"

namespace gigapose {

// y = ReLU(BN(conv3x3(x, s))); y = BN(conv3x3(y)); out = ReLU(shortcut(x) + y); shortcut = 1x1 conv + BN
// when s != 1 (LoFTR BasicBlock).
class BasicBlockImpl : public torch::nn::Module {
 public:
  BasicBlockImpl(int64_t in_planes, int64_t planes, int64_t stride, double bn_eps);
  torch::Tensor forward(const torch::Tensor& x);

 private:
  torch::nn::Conv2d conv1_{nullptr}, conv2_{nullptr};
  torch::nn::BatchNorm2d bn1_{nullptr}, bn2_{nullptr};
  torch::nn::Sequential downsample_{nullptr};
};
TORCH_MODULE(BasicBlock);

struct IstBackboneOutputs {
  torch::Tensor input_resized;  // B x 3 x S x S (S = input_size): what reaches conv1
  torch::Tensor layer2_out, layer3_out, layer4_out;  // stage outputs (layer4 before layer4_outconv)
  torch::Tensor features;       // B x descriptor x S/16 x S/16
};

class IstBackboneImpl : public torch::nn::Module {
 public:
  explicit IstBackboneImpl(const IstNetArchitecture& arch);
  // images B x 3 x H x W -> B x descriptor x 16 x 16 (for input_size 256), unnormalised.
  torch::Tensor forward(const torch::Tensor& images) { return Forward(images, false).features; }
  // With intermediates = true, also returns input_resized and the stage outputs. input_size > 0 resizes the
  // input to that size instead of the architecture's (features of S / 16 x S / 16).
  IstBackboneOutputs Forward(const torch::Tensor& images, bool intermediates, int input_size = 0);

 private:
  IstNetArchitecture arch_;
  torch::nn::Conv2d conv1_{nullptr}, outconv_{nullptr};
  torch::nn::BatchNorm2d bn1_{nullptr};
  torch::nn::Sequential layer1_{nullptr}, layer2_{nullptr}, layer3_{nullptr}, layer4_{nullptr};
};
TORCH_MODULE(IstBackbone);

struct RegressorOutput {
  torch::Tensor scale;    // N, linear relative scale (template crop -> query crop)
  torch::Tensor cos_sin;  // N x 2, tanh output; L2-normalised only in the forward (training) path
  torch::Tensor cos_sin_raw;  // N x 2, the tanh output before any normalisation (what inference uses)
};

class RegressorImpl : public torch::nn::Module {
 public:
  explicit RegressorImpl(const IstNetArchitecture& arch);
  // input N x 2d = concat[query feature, template feature]; normalize: L2-normalise (cos, sin).
  RegressorOutput forward(const torch::Tensor& input, bool normalize);

 private:
  bool use_tanh_;
  torch::nn::Sequential scale_predictor_{nullptr}, inplane_predictor_{nullptr};
};
TORCH_MODULE(Regressor);

struct IstForwardOutput {
  torch::Tensor regressor_input;  // V x 2d, the valid pairs (batch-major, slot order)
  torch::Tensor scale;            // V
  torch::Tensor cos_sin;          // V x 2, L2-normalised when arch.normalize_output
  torch::Tensor cos_sin_raw;      // V x 2, before that normalisation (training diagnostics, norm penalty)
};

struct IstInferenceOutput {
  torch::Tensor scale;    // B x N, -1000 in empty slots
  torch::Tensor cos_sin;  // B x N x 2, raw tanh output, -1000 in empty slots
};

class IstNetImpl : public torch::nn::Module {
 public:
  explicit IstNetImpl(const IstNetArchitecture& arch);

  // Training path (ISTNet.forward): features of both image sets, gather, regress, normalise.
  // src_images/tar_images B x 3 x H x W; src_pts/tar_pts B x N x 2 int64 (x, y), -1 = empty.
  IstForwardOutput Forward(const torch::Tensor& src_images, const torch::Tensor& tar_images,
                           const torch::Tensor& src_pts, const torch::Tensor& tar_pts);
  // Test path (ISTNet.inference) on precomputed features B x C x h x w; raw (cos, sin); slot layout.
  IstInferenceOutput Inference(const torch::Tensor& src_feat, const torch::Tensor& tar_feat,
                               const torch::Tensor& src_pts, const torch::Tensor& tar_pts);
  // Gathers the valid pairs' regressor input V x 2d = [tar feature, src feature]; valid[b, n] = every
  // coordinate of both points >= 0. Throws on coordinates outside the feature grid.
  torch::Tensor GatherPairs(const torch::Tensor& src_feat, const torch::Tensor& tar_feat,
                            const torch::Tensor& src_pts, const torch::Tensor& tar_pts, torch::Tensor* valid);
  // Kaiming-normal (fan_in, relu) convs and Linears with zero biases (ISTNet._init_weights), BN (1, 0).
  void InitRandom();

  const IstNetArchitecture& arch() const { return arch_; }
  IstBackbone backbone{nullptr};
  Regressor regressor{nullptr};

 private:
  IstNetArchitecture arch_;
};
TORCH_MODULE(IstNet);

}  // namespace gigapose
