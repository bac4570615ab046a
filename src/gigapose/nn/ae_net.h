#pragma once

// F_ae: port of DINOv2's DinoVisionTransformer (dinov2/models/vision_transformer.py, commit 4d83ffd) as used
// by GigaPose's AENet (src/models/network/ae_net.py); docs/REFERENCE.md §4. LibTorch header: only
// the nn layer includes it (upper layers use gigapose_networks.h).
//
// Parameter names are the official ones (cls_token, pos_embed, mask_token, patch_embed.proj.*,
// blocks.<i>.{norm1, attn.qkv, attn.proj, ls1.gamma, norm2, mlp.fc1, mlp.fc2, ls2.gamma}, norm.*), so the
// DINOv2 state dict maps 1:1 onto named_parameters().
//
// Shapes: images B x 3 x H x W float (CLIP-normalised, H, W multiples of the patch size); tokens
// B x (1 + h*w) x D with the class token first and patches in row-major (row, column) order.

#include <map>
#include <mutex>
#include <utility>
#include <vector>

#include <torch/torch.h>

#include "gigapose/nn/ae_network.h"
#include "gigapose/nn/network_architecture.h"

namespace gigapose {

// x * gamma (dinov2/layers/layer_scale.py).
class LayerScaleImpl : public torch::nn::Module {
 public:
  explicit LayerScaleImpl(int64_t dim, double init_value = 1.0);
  torch::Tensor forward(const torch::Tensor& x) { return x * gamma; }
  torch::Tensor gamma;
};
TORCH_MODULE(LayerScale);

// Multi-head self-attention; qkv rows are [all q | all k | all v], head h = contiguous head_dim slice.
class AttentionImpl : public torch::nn::Module {
 public:
  AttentionImpl(int64_t dim, int64_t num_heads, bool qkv_bias, bool proj_bias);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Linear qkv{nullptr}, proj{nullptr};

 private:
  int64_t num_heads_;
  double scale_;
};
TORCH_MODULE(Attention);

// fc1 -> exact (erf) GELU -> fc2 ("mlp"), or w12 -> SiLU(x1) * x2 -> w3 ("swiglu").
class FeedForwardImpl : public torch::nn::Module {
 public:
  FeedForwardImpl(int64_t dim, int64_t hidden, const std::string& type, bool bias);
  torch::Tensor forward(const torch::Tensor& x);

 private:
  bool swiglu_;
  torch::nn::Linear fc1_{nullptr}, fc2_{nullptr};  // fc1/fc2 or w12/w3
};
TORCH_MODULE(FeedForward);

// Pre-norm block: x + ls1(attn(norm1(x))), then + ls2(mlp(norm2(x))).
class BlockImpl : public torch::nn::Module {
 public:
  explicit BlockImpl(const AeNetArchitecture& arch);
  torch::Tensor forward(torch::Tensor x);

 private:
  torch::nn::LayerNorm norm1_{nullptr}, norm2_{nullptr};
  Attention attn_{nullptr};
  FeedForward mlp_{nullptr};
  LayerScale ls1_{nullptr}, ls2_{nullptr};
};
TORCH_MODULE(Block);

struct VitFeatures {
  std::vector<torch::Tensor> block_outputs;  // after each block, B x (1+hw) x D (only when requested)
  torch::Tensor x_prenorm;                   // last block output, B x (1+hw) x D
  torch::Tensor x_norm;                      // final LayerNorm of x_prenorm (only when requested)
};

class DinoVisionTransformerImpl : public AeNetworkImpl {
 public:
  explicit DinoVisionTransformerImpl(const AeNetArchitecture& arch);

  // Class token + patch embeddings + interpolated positional embedding: B x (1+hw) x D.
  torch::Tensor PrepareTokens(const torch::Tensor& images);
  // DINOv2 interpolate_pos_encoding for an H x W input: 1 x (1+hw) x D in pos_embed's dtype. The patch
  // grid is resized bicubically (align_corners false, no antialias) by scale factor (n + offset) / M,
  // computed in float32 from pos_embed; cached per (H, W, dtype) until ClearCache().
  torch::Tensor InterpolatePosEncoding(int64_t height, int64_t width);
  // forward_features: tokens through every block (and optionally the final norm / per-block outputs).
  VitFeatures ForwardFeatures(const torch::Tensor& images, bool with_norm = false, bool with_blocks = false);
  // GigaPose AENet output: x_prenorm patch tokens -> B x D x h x w, L2-normalised over D (computed in
  // float32 whatever the module dtype; F.normalize eps 1e-12). Output float32.
  torch::Tensor AeFeatures(const torch::Tensor& images) override;
  // DINOv2-style initialisation (Linear trunc-normal std 0.02 via clamping at 2 sigma, zero biases,
  // pos_embed trunc-normal 0.02, cls_token N(0, 1e-6^2), LayerScale = 1) from the global torch seed.
  void InitRandom() override;
  void ClearCache() override;

  const AeNetArchitecture& arch() const { return arch_; }

  torch::Tensor cls_token, pos_embed, mask_token;

 private:
  AeNetArchitecture arch_;
  torch::nn::Conv2d proj_{nullptr};  // patch_embed.proj
  torch::nn::ModuleList blocks_{nullptr};
  torch::nn::LayerNorm norm_{nullptr};
  std::mutex cache_mutex_;
  std::map<std::tuple<int64_t, int64_t, int>, torch::Tensor> pos_cache_;
};
TORCH_MODULE(DinoVisionTransformer);

}  // namespace gigapose
