#include "gigapose/nn/ae_net.h"

#include <cmath>

#include "gigapose/nn/dnnl_linear.h"
#include "gigapose/util/check.h"

namespace gigapose {

namespace F = torch::nn::functional;

LayerScaleImpl::LayerScaleImpl(int64_t dim, double init_value) {
  gamma = register_parameter("gamma", torch::full({dim}, init_value));
}

AttentionImpl::AttentionImpl(int64_t dim, int64_t num_heads, bool qkv_bias, bool proj_bias)
    : num_heads_(num_heads), scale_(std::pow(static_cast<double>(dim / num_heads), -0.5)) {
  qkv = register_module("qkv", torch::nn::Linear(torch::nn::LinearOptions(dim, 3 * dim).bias(qkv_bias)));
  proj = register_module("proj", torch::nn::Linear(torch::nn::LinearOptions(dim, dim).bias(proj_bias)));
}

torch::Tensor AttentionImpl::forward(const torch::Tensor& x) {
  const int64_t b = x.size(0), n = x.size(1), c = x.size(2);
  // (B, N, 3, heads, head_dim) -> (3, B, heads, N, head_dim), as dinov2/layers/attention.py.
  const torch::Tensor qkv_out = LinearForward(qkv, x).reshape({b, n, 3, num_heads_, c / num_heads_}).permute({2, 0, 3, 1, 4});
  const torch::Tensor q = qkv_out[0] * scale_;
  const torch::Tensor k = qkv_out[1], v = qkv_out[2];
  const torch::Tensor attn = torch::matmul(q, k.transpose(-2, -1)).softmax(-1);
  return LinearForward(proj, torch::matmul(attn, v).transpose(1, 2).reshape({b, n, c}));
}

FeedForwardImpl::FeedForwardImpl(int64_t dim, int64_t hidden, const std::string& type, bool bias)
    : swiglu_(type == "swiglu") {
  if (swiglu_) {
    fc1_ = register_module("w12", torch::nn::Linear(torch::nn::LinearOptions(dim, 2 * hidden).bias(bias)));
    fc2_ = register_module("w3", torch::nn::Linear(torch::nn::LinearOptions(hidden, dim).bias(bias)));
  } else {
    fc1_ = register_module("fc1", torch::nn::Linear(torch::nn::LinearOptions(dim, hidden).bias(bias)));
    fc2_ = register_module("fc2", torch::nn::Linear(torch::nn::LinearOptions(hidden, dim).bias(bias)));
  }
}

torch::Tensor FeedForwardImpl::forward(const torch::Tensor& x) {
  if (swiglu_) {
    const std::vector<torch::Tensor> x12 = LinearForward(fc1_, x).chunk(2, -1);
    return LinearForward(fc2_, F::silu(x12[0]) * x12[1]);
  }
  return LinearForward(fc2_, torch::gelu(LinearForward(fc1_, x)));  // exact erf GELU (nn.GELU default)
}

BlockImpl::BlockImpl(const AeNetArchitecture& a) {
  const int64_t d = a.embed_dim;
  norm1_ = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d}).eps(a.layernorm_eps)));
  attn_ = register_module("attn", Attention(d, a.num_heads, a.qkv_bias, a.proj_bias));
  if (a.layerscale) ls1_ = register_module("ls1", LayerScale(d, 1.0));
  norm2_ = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d}).eps(a.layernorm_eps)));
  mlp_ = register_module("mlp", FeedForward(d, a.ffn_hidden, a.ffn_layer, a.ffn_bias));
  if (a.layerscale) ls2_ = register_module("ls2", LayerScale(d, 1.0));
}

torch::Tensor BlockImpl::forward(torch::Tensor x) {
  torch::Tensor y = attn_(norm1_(x));
  if (ls1_) y = ls1_(y);
  x = x + y;
  y = mlp_(norm2_(x));
  if (ls2_) y = ls2_(y);
  return x + y;
}

DinoVisionTransformerImpl::DinoVisionTransformerImpl(const AeNetArchitecture& arch) : arch_(arch) {
  arch_.Check();
  const int64_t d = arch_.embed_dim, grid = arch_.pos_grid();
  cls_token = register_parameter("cls_token", torch::zeros({1, 1, d}));
  pos_embed = register_parameter("pos_embed", torch::zeros({1, grid * grid + 1, d}));
  mask_token = register_parameter("mask_token", torch::zeros({1, d}));
  auto patch_embed = register_module("patch_embed", std::make_shared<torch::nn::Module>());
  proj_ = patch_embed->register_module(
      "proj", torch::nn::Conv2d(torch::nn::Conv2dOptions(3, d, arch_.patch_size).stride(arch_.patch_size)));
  blocks_ = register_module("blocks", torch::nn::ModuleList());
  for (int i = 0; i < arch_.depth; ++i) blocks_->push_back(Block(arch_));
  norm_ = register_module("norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d}).eps(arch_.layernorm_eps)));
}

void DinoVisionTransformerImpl::ClearCache() {
  std::lock_guard<std::mutex> lock(cache_mutex_);
  pos_cache_.clear();
}

torch::Tensor DinoVisionTransformerImpl::InterpolatePosEncoding(int64_t height, int64_t width) {
  const int64_t h0 = height / arch_.patch_size, w0 = width / arch_.patch_size;
  const int64_t n_full = pos_embed.size(1) - 1;
  if (h0 * w0 == n_full && height == width) return pos_embed;
  const auto key = std::make_tuple(height, width, static_cast<int>(pos_embed.scalar_type()));
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    auto it = pos_cache_.find(key);
    if (it != pos_cache_.end()) return it->second;
  }
  torch::Tensor table;
  {
    torch::NoGradGuard no_grad;
    const torch::Tensor pe = pos_embed.detach().to(torch::kFloat32);
    const int64_t m = static_cast<int64_t>(std::lround(std::sqrt(static_cast<double>(n_full))));
    GP_CHECK(m * m == n_full) << "pos_embed has " << n_full << " patch rows, not a square grid";
    const int64_t dim = pe.size(2);
    const torch::Tensor grid = pe.slice(1, 1).reshape({1, m, m, dim}).permute({0, 3, 1, 2});
    auto options = F::InterpolateFuncOptions().mode(torch::kBicubic).align_corners(false).recompute_scale_factor(false);
    if (arch_.interpolate_offset > 0) {
      // DINOv2 passes a scale factor, so the sampling uses M / (n + offset), not M / n.
      const double sh = (static_cast<double>(h0) + arch_.interpolate_offset) / static_cast<double>(m);
      const double sw = (static_cast<double>(w0) + arch_.interpolate_offset) / static_cast<double>(m);
      options.scale_factor(std::vector<double>{sh, sw});
    } else {
      options.size(std::vector<int64_t>{h0, w0});
    }
    const torch::Tensor resized = F::interpolate(grid, options);
    GP_CHECK(resized.size(2) == h0 && resized.size(3) == w0)
        << "pos_embed interpolation gave " << resized.size(2) << "x" << resized.size(3) << ", expected " << h0 << "x"
        << w0;
    const torch::Tensor patch = resized.permute({0, 2, 3, 1}).reshape({1, -1, dim});
    table = torch::cat({pe.slice(1, 0, 1), patch}, 1).to(pos_embed.scalar_type()).contiguous();
  }
  std::lock_guard<std::mutex> lock(cache_mutex_);
  pos_cache_[key] = table;
  return table;
}

torch::Tensor DinoVisionTransformerImpl::PrepareTokens(const torch::Tensor& images) {
  GP_CHECK(images.dim() == 4 && images.size(1) == 3)
      << "ViT input must be B x 3 x H x W, got " << images.sizes();
  GP_CHECK(images.size(2) % arch_.patch_size == 0 && images.size(3) % arch_.patch_size == 0)
      << "ViT input size " << images.size(2) << "x" << images.size(3) << " is not a multiple of the patch size "
      << arch_.patch_size;
  const int64_t b = images.size(0);
  torch::Tensor x = proj_(images).flatten(2).transpose(1, 2);
  x = torch::cat({cls_token.expand({b, -1, -1}), x}, 1);
  return x + InterpolatePosEncoding(images.size(2), images.size(3));
}

VitFeatures DinoVisionTransformerImpl::ForwardFeatures(const torch::Tensor& images, bool with_norm,
                                                       bool with_blocks) {
  VitFeatures out;
  torch::Tensor x = PrepareTokens(images);
  for (const auto& block : *blocks_) {
    x = block->as<Block>()->forward(x);
    if (with_blocks) out.block_outputs.push_back(x);
  }
  out.x_prenorm = x;
  if (with_norm) out.x_norm = norm_(x);
  return out;
}

torch::Tensor DinoVisionTransformerImpl::AeFeatures(const torch::Tensor& images) {
  GP_CHECK(images.dim() == 4) << "ViT input must be B x 3 x H x W, got " << images.sizes();
  const int64_t h = images.size(2) / arch_.patch_size, w = images.size(3) / arch_.patch_size;
  const torch::Tensor tokens = ForwardFeatures(images).x_prenorm.slice(1, 1).to(torch::kFloat32);
  const int64_t b = tokens.size(0), d = tokens.size(2);
  const torch::Tensor grid = tokens.reshape({b, h, w, d}).permute({0, 3, 1, 2});
  return F::normalize(grid, F::NormalizeFuncOptions().dim(1)).contiguous();
}

void DinoVisionTransformerImpl::InitRandom() {
  torch::NoGradGuard no_grad;
  auto trunc_normal = [](torch::Tensor t, double std) { t.normal_(0.0, std).clamp_(-2.0 * std, 2.0 * std); };
  trunc_normal(pos_embed, 0.02);
  cls_token.normal_(0.0, 1e-6);
  mask_token.zero_();
  for (auto& item : named_modules()) {
    if (auto* linear = item.value()->as<torch::nn::Linear>()) {
      trunc_normal(linear->weight, 0.02);
      if (linear->bias.defined()) linear->bias.zero_();
    } else if (auto* ln = item.value()->as<torch::nn::LayerNorm>()) {
      ln->weight.fill_(1.0);
      ln->bias.zero_();
    } else if (auto* ls = item.value()->as<LayerScale>()) {
      ls->gamma.fill_(1.0);
    }
  }
  ClearCache();
}

}  // namespace gigapose
