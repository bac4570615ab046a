#pragma once

// Architecture descriptions of GigaPose's two networks (torch-free; docs/REFERENCE.md §4, §5).
//
//   F_ae  = DINOv2 ViT (dinov2/models/vision_transformer.py DinoVisionTransformer), official: ViT-L/14.
//   F_ist = GigaPose ISTNet (src/models/network/ist_net.py): modified ResNet backbone + Regressor heads.
//
// These structs are what the weight file's metadata stores (JSON), so one binary runs the official ViT-L
// model or any smaller one. ExpectedTensors() lists every tensor (official state-dict name, shape, dtype)
// that a network of that architecture has, without building it.

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace gigapose {

struct IstNetArchitecture;

// F_ae. Three designs (type):
//   "dinov2_vit" (the reference): DINOv2 ViT; defaults = dinov2_vitl14 (dinov2/hub/backbones.py, vit_large);
//   "resnet" (a project option, for small CPU-trained models): the F_ist backbone design (LoFTR ResNet, 4 stages
//     of 2 BasicBlocks, input resized to input_size, 1x1 out-conv to embed_dim), features L2-normalised like
//     the ViT's. Uses embed_dim, input_size, initial_dim, block_dims, bn_eps; the ViT fields are ignored.
//   "mobilenet_v2" (a project option, for an ImageNet-initialised F_ae; mobilenet_v2.h): the Keras-applications
//     MobileNetV2 trunk (width_multiplier alpha) cut after inverted-residual block cut_block, input resized to
//     input_size, a 1x1 projection (with bias) to embed_dim, L2-normalised. Uses embed_dim, input_size,
//     width_multiplier, cut_block, bn_eps (Keras: 1e-3).
struct AeNetArchitecture {
  std::string type = "dinov2_vit";  // "dinov2_vit", "resnet" or "mobilenet_v2"
  int embed_dim = 1024;           // feature width D (ViT-L 1024, ViT-S 384; resnet: the out-conv channels)
  int depth = 24;                 // number of transformer blocks
  int num_heads = 16;             // attention heads (head_dim = embed_dim / num_heads)
  int patch_size = 14;            // patch_embed.proj kernel = stride
  int img_size = 518;             // pre-training size: pos_embed has (img_size/patch)^2 + 1 rows (37x37+1)
  int ffn_hidden = 4096;          // MLP hidden width (mlp_ratio 4); for swiglu: the fused hidden width
  std::string ffn_layer = "mlp";  // "mlp" (fc1, GELU, fc2) or "swiglu" (w12, SiLU-gate, w3; ViT-g)
  bool layerscale = true;         // init_values 1.0 -> LayerScale ls1/ls2 present
  bool qkv_bias = true;           // qkv Linear with bias
  bool ffn_bias = true;           // MLP Linears with bias
  bool proj_bias = true;          // attention output projection with bias
  double layernorm_eps = 1e-6;    // LayerNorm eps (vision_transformer.py: partial(nn.LayerNorm, eps=1e-6))
  double interpolate_offset = 0.1;  // pos-embed resize by scale factor (n + offset) / M (0: by size)
  int num_register_tokens = 0;    // GigaPose uses the model without registers (only 0 supported)
  // type "resnet" only (IstNetArchitecture's backbone fields):
  int input_size = 256;                           // the 224 crop is resized to this (16 x 16 output at stride 16)
  int initial_dim = 32;                           // conv1 channels = block_dims[0]
  std::vector<int> block_dims = {32, 64, 96, 192};  // stage widths, strides [1, 2, 2, 2]
  double bn_eps = 1e-5;                           // (mobilenet_v2: 1e-3, set by MobileNetV2())
  // type "mobilenet_v2" only:
  double width_multiplier = 1.0;  // Keras alpha (the nsfwjs / ImageNet weights: 1.0)
  int cut_block = 12;             // last inverted-residual block kept, 0..16 (12: stride 16, 96 channels)

  bool is_vit() const { return type == "dinov2_vit"; }
  // The default MobileNetV2 F_ae (alpha 1.0, cut after block 12, input 256, bn_eps 1e-3) with projection D.
  static AeNetArchitecture MobileNetV2(int embed_dim = 128, int cut_block = 12);
  // The equivalent ISTNet description of a "resnet" F_ae's backbone (descriptor_size = embed_dim).
  IstNetArchitecture BackboneArchitecture() const;

  int head_dim() const { return embed_dim / num_heads; }
  int pos_grid() const { return img_size / patch_size; }
  void Check() const;
  // Named presets: "vit_s", "vit_b", "vit_l", "vit_g" (DINOv2 hub dims, patch 14, img 518), "vit_tiny"
  // (the 96-dim, depth-3, 3-head model of fixtures/reference/vit_small_config.pt), "resnet_s" (type resnet,
  // block_dims 32-64-96-192, D = 192) and "mobilenet_v2" (MobileNetV2(128, 12)).
  static AeNetArchitecture Preset(const std::string& name);
  static std::vector<std::string> PresetNames();
};

// ISTNet with the ResNet backbone (configs/model/ist_net/resnet.yaml defaults).
struct IstNetArchitecture {
  int input_dim = 3;                               // image channels
  int input_size = 256;                            // the backbone resizes its 224 input to this (bilinear, ac=True)
  int initial_dim = 128;                           // conv1 output channels
  std::vector<int> block_dims = {128, 192, 256, 512};  // 4 stages of 2 BasicBlocks, strides [1, 2, 2, 2]
  int descriptor_size = 256;                       // layer4_outconv output channels
  int hidden_dim = 256;                            // regressor: Linear(2d -> 2h), Linear(2h -> h), Linear(h -> 1|2)
  bool use_tanh_act = true;                        // Tanh on the in-plane head
  bool normalize_output = true;                    // L2-normalise (cos, sin) in forward (training) mode
  double bn_eps = 1e-5;                            // BatchNorm eps (PyTorch default)

  void Check() const;
};

// One inverted-residual block of a Keras MobileNetV2 (keras_applications/mobilenet_v2.py): 1x1 expand (not
// in block 0) + BN + ReLU6, [ZeroPadding (0, 1) (0, 1) when stride 2] 3x3 depthwise + BN + ReLU6, 1x1 project +
// BN, and the residual add when stride 1 and in == out. Keras layer names: prefix "block_<id>_" (block 0:
// "expanded_conv_") + expand, expand_BN, depthwise, depthwise_BN, project, project_BN.
struct MobileNetV2Block {
  int id = 0;
  std::string prefix;   // "expanded_conv_" or "block_<id>_"
  int in_channels = 0, expanded_channels = 0, out_channels = 0;
  int stride = 1;
  bool has_expand = true;
  bool residual = false;
};
// The stem width (Conv1 filters) and blocks 0..cut_block for width multiplier alpha (Keras _make_divisible).
int MobileNetV2StemChannels(double width_multiplier);
std::vector<MobileNetV2Block> MobileNetV2Blocks(double width_multiplier, int cut_block);

struct NetworkArchitecture {
  bool has_ae = true;
  bool has_ist = true;
  AeNetArchitecture ae;
  IstNetArchitecture ist;

  void Check() const;
};

nlohmann::json ToJson(const AeNetArchitecture& arch);
nlohmann::json ToJson(const IstNetArchitecture& arch);
nlohmann::json ToJson(const NetworkArchitecture& arch);  // {"ae": {...}, "ist": {...}} (absent parts omitted)
// Throw gigapose::Error naming the field when a field is missing or has the wrong type/value.
AeNetArchitecture AeNetArchitectureFromJson(const nlohmann::json& json);
IstNetArchitecture IstNetArchitectureFromJson(const nlohmann::json& json);
NetworkArchitecture NetworkArchitectureFromJson(const nlohmann::json& json);

struct TensorSpec {
  std::string name;            // official name without network prefix ("blocks.0.attn.qkv.weight")
  std::vector<int64_t> shape;
  std::string dtype = "float32";  // "float32" or "int64" (BatchNorm num_batches_tracked)
};

// Every tensor of the network, in the official state-dict order.
std::vector<TensorSpec> ExpectedTensors(const AeNetArchitecture& arch);
std::vector<TensorSpec> ExpectedTensors(const IstNetArchitecture& arch);
// Both networks, with the weight-file prefixes "ae." and "ist.".
std::vector<TensorSpec> ExpectedTensors(const NetworkArchitecture& arch);

int64_t NumParameters(const AeNetArchitecture& arch);  // float elements
int64_t NumParameters(const IstNetArchitecture& arch);

// Multiply-add FLOPs (2 per MAC) of one 224x224 image (input_size crop) through the network:
// F_ae: patch embedding, every block's Linears and both attention matmuls (257 tokens at 224).
// F_ist: every convolution of the backbone at input_size, including the 1x1 outconv (resize/BN/ReLU ignored).
double ForwardFlops(const AeNetArchitecture& arch, int image_size = 224);
double ForwardFlops(const IstNetArchitecture& arch);
// Regressor FLOPs per (query, template) pair (both heads).
double RegressorFlopsPerPair(const IstNetArchitecture& arch);

}  // namespace gigapose
