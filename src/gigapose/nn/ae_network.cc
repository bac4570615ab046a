#include "gigapose/nn/ae_network.h"

#include "gigapose/nn/ae_net.h"
#include "gigapose/nn/mobilenet_v2.h"
#include "gigapose/util/check.h"

namespace gigapose {

namespace F = torch::nn::functional;

ResNetAeImpl::ResNetAeImpl(const AeNetArchitecture& arch) : arch_(arch) {
  arch_.Check();
  GP_CHECK(arch_.type == "resnet") << "ResNetAeImpl needs an architecture of type resnet, got " << arch_.type;
  backbone_ = register_module("backbone", IstBackbone(arch_.BackboneArchitecture()));
}

torch::Tensor AeNetworkImpl::AeFeaturesOnGrid(const torch::Tensor&, int grid) {
  GP_CHECK(false) << "this F_ae has no features on a " << grid << " x " << grid << " grid (only the resnet F_ae)";
  return {};
}

torch::Tensor ResNetAeImpl::AeFeatures(const torch::Tensor& images) { return AeFeaturesOnGrid(images, 0); }

// grid 0 = the architecture's input size (16 x 16 for 256).
torch::Tensor ResNetAeImpl::AeFeaturesOnGrid(const torch::Tensor& images, int grid) {
  GP_CHECK(images.dim() == 4 && images.size(1) == 3) << "F_ae input must be B x 3 x H x W, got " << images.sizes();
  GP_CHECK(grid >= 0 && grid <= 32) << "F_ae grid must be in [0, 32] (0 = the architecture's input size), got " << grid;
  const torch::Tensor features = backbone_->Forward(images, false, 16 * grid).features.to(torch::kFloat32);
  return F::normalize(features, F::NormalizeFuncOptions().dim(1)).contiguous();
}

void ResNetAeImpl::InitRandom() {
  torch::NoGradGuard no_grad;
  for (auto& item : named_modules()) {
    if (auto* conv = item.value()->as<torch::nn::Conv2d>()) {
      torch::nn::init::kaiming_normal_(conv->weight, 0.0, torch::kFanIn, torch::kReLU);
      if (conv->bias.defined()) conv->bias.zero_();
    } else if (auto* bn = item.value()->as<torch::nn::BatchNorm2d>()) {
      bn->weight.fill_(1.0);
      bn->bias.zero_();
      bn->running_mean.zero_();
      bn->running_var.fill_(1.0);
    }
  }
}

std::shared_ptr<AeNetworkImpl> MakeAeNetwork(const AeNetArchitecture& arch) {
  arch.Check();
  if (arch.type == "resnet") return std::make_shared<ResNetAeImpl>(arch);
  if (arch.type == "mobilenet_v2") return std::make_shared<MobileNetV2AeImpl>(arch);
  return std::make_shared<DinoVisionTransformerImpl>(arch);
}

}  // namespace gigapose
