#pragma once

// The F_ae interface: what onboarding, training and validation need from the appearance network. Three
// implementations (network_architecture.h AeNetArchitecture::type):
//   DinoVisionTransformerImpl (ae_net.h): DINOv2 ViT, the reference's F_ae (official weights load into it);
//   ResNetAeImpl (below): the F_ist ResNet backbone design used as F_ae (a project option for small models
//   trained on a CPU);
//   MobileNetV2AeImpl (mobilenet_v2.h): an ImageNet MobileNetV2 trunk + projection (a project option: the one
//   pretrained initialisation reachable here).
// LibTorch header, nn layer only.
//
// Shapes: images B x 3 x 224 x 224 float (CLIP-normalised) -> features B x D x 16 x 16 float32, L2-normalised
// over D (the patch descriptors of LocalSimilarity and of the InfoNCE loss).

#include <memory>

#include <torch/torch.h>

#include "gigapose/nn/ist_net.h"
#include "gigapose/nn/network_architecture.h"

namespace gigapose {

class AeNetworkImpl : public torch::nn::Module {
 public:
  virtual torch::Tensor AeFeatures(const torch::Tensor& images) = 0;
  // The features on a grid x grid cell grid instead of 16 x 16 (the input resized to 16 x grid pixels first):
  // cheaper by about (grid / 16)^2. Only the ResNet F_ae has it; the others throw.
  virtual torch::Tensor AeFeaturesOnGrid(const torch::Tensor& images, int grid);
  // Initialisation of a network trained from scratch, from the global torch seed.
  virtual void InitRandom() = 0;
  // Drops values cached from the parameters (call after changing them).
  virtual void ClearCache() {}
  // The largest batch worth running at inference (0 = no limit): per-image time grows with the batch for some
  // designs on the CPU (docs/BENCHMARKS.md, "F_ae batch size").
  virtual int PreferredBatchSize() const { return 0; }
};

// ResNet F_ae: IstBackbone (ist_net.h; registered as "backbone", so tensors are "backbone.*" as in
// ExpectedTensors) -> L2-normalise over channels. BatchNorm follows train()/eval().
class ResNetAeImpl : public AeNetworkImpl {
 public:
  explicit ResNetAeImpl(const AeNetArchitecture& arch);
  torch::Tensor AeFeatures(const torch::Tensor& images) override;
  torch::Tensor AeFeaturesOnGrid(const torch::Tensor& images, int grid) override;
  void InitRandom() override;  // convolutions Kaiming-normal (fan-in, ReLU), BatchNorm 1 / 0 (as IstNet)
  const AeNetArchitecture& arch() const { return arch_; }

 private:
  AeNetArchitecture arch_;
  IstBackbone backbone_{nullptr};
};

// The F_ae of `arch.type` (throws on an unknown type).
std::shared_ptr<AeNetworkImpl> MakeAeNetwork(const AeNetArchitecture& arch);

}  // namespace gigapose
