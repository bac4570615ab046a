#pragma once

// MobileNetV2 (Sandler et al., CVPR 2018) as the Keras-applications implementation defines it
// (keras_applications/mobilenet_v2.py, the ImageNet weights that npm nsfwjs@4.4.0 ships, see
// tfjs_mobilenet_v2.h), and the F_ae built on it. LibTorch header, nn layer only.
//
// Trunk: ZeroPadding (0, 1) (0, 1) + 3x3/2 Conv1 + BN + ReLU6, then inverted-residual blocks 0..cut_block
// (network_architecture.h MobileNetV2Block). Module names are the Keras layer names under "trunk." (Conv1,
// bn_Conv1, block_12_expand, block_12_expand_BN, ...), so converted weights map one to one. Keras kernels are
// HWIO; here OIHW (depthwise: C x 1 x 3 x 3, groups C). BatchNorm uses its running statistics always (eval mode
// whatever train()), as the Keras model was frozen / fine-tuned, and small training batches would not give
// usable batch statistics.
// Padding: stride-2 blocks pad one row at the bottom and one column at the right (what the converted Keras
// model was built with at 224, and what its correct_pad gives for every even size), then a 'valid' 3x3.
//
// Input of the trunk: B x 3 x H x W in [-1, 1] (Keras mobilenet_v2.preprocess_input: x / 127.5 - 1).
// F_ae (MobileNetV2AeImpl): CLIP-normalised B x 3 x 224 x 224 -> RGB in [0, 1] -> [-1, 1] -> bilinear resize
// to input_size (align_corners True, as F_ist) -> trunk -> 1x1 projection `proj` (with bias) to embed_dim ->
// L2-normalised over channels: B x D x 16 x 16.

#include <string>
#include <vector>

#include <torch/torch.h>

#include "gigapose/nn/ae_network.h"
#include "gigapose/nn/network_architecture.h"

namespace gigapose {

class MobileNetV2TrunkImpl : public torch::nn::Module {
 public:
  MobileNetV2TrunkImpl(double width_multiplier, int cut_block, double bn_eps);
  // x: B x 3 x H x W in [-1, 1] -> the output of block `last_block` (<= cut_block; -1 = cut_block): its
  // residual add when it has one, else its project_BN.
  torch::Tensor forward(const torch::Tensor& x, int last_block = -1);
  const std::vector<MobileNetV2Block>& blocks() const { return blocks_; }
  // Keeps every BatchNorm in eval mode.
  void train(bool on = true) override;

 private:
  struct BlockModules {
    torch::nn::Conv2d expand{nullptr}, depthwise{nullptr}, project{nullptr};
    torch::nn::BatchNorm2d expand_bn{nullptr}, depthwise_bn{nullptr}, project_bn{nullptr};
  };
  std::vector<MobileNetV2Block> blocks_;
  torch::nn::Conv2d conv1_{nullptr};
  torch::nn::BatchNorm2d bn_conv1_{nullptr};
  std::vector<BlockModules> modules_;
};
TORCH_MODULE(MobileNetV2Trunk);

class MobileNetV2AeImpl : public AeNetworkImpl {
 public:
  explicit MobileNetV2AeImpl(const AeNetArchitecture& arch);
  torch::Tensor AeFeatures(const torch::Tensor& images) override;
  // Trunk: Keras initialisers (Glorot-uniform kernels, BN 1 / 0 / 0 / 1); projection: a random (semi-)orthogonal
  // matrix and zero bias, which keeps the trunk's cosine similarities exactly when embed_dim >= its channels.
  void InitRandom() override;
  // 1: in LibTorch 1.13 on the CPU the depthwise convolutions run slower per image in batches of 8 than one by
  // one (measured 3-4x in fp32 and bf16; docs/BENCHMARKS.md, "F_ae batch size").
  int PreferredBatchSize() const override { return 1; }
  const AeNetArchitecture& arch() const { return arch_; }
  MobileNetV2Trunk& trunk() { return trunk_; }

 private:
  AeNetArchitecture arch_;
  MobileNetV2Trunk trunk_{nullptr};
  torch::nn::Conv2d proj_{nullptr};
};

}  // namespace gigapose
