#include "gigapose/nn/network_architecture.h"

#include <algorithm>
#include <set>

#include <nlohmann/json.hpp>

#include "gigapose/util/check.h"

namespace gigapose {

using nlohmann::json;

void AeNetArchitecture::Check() const {
  GP_CHECK(type == "dinov2_vit" || type == "resnet" || type == "mobilenet_v2")
      << "F_ae architecture type '" << type << "' is not one of dinov2_vit, resnet, mobilenet_v2";
  if (type == "mobilenet_v2") {
    GP_CHECK(embed_dim > 0) << "mobilenet_v2 F_ae: embed_dim " << embed_dim << " must be > 0";
    GP_CHECK(width_multiplier > 0 && width_multiplier <= 2)
        << "mobilenet_v2 F_ae: width_multiplier " << width_multiplier << " must be in (0, 2]";
    GP_CHECK(cut_block >= 0 && cut_block <= 16)
        << "mobilenet_v2 F_ae: cut_block " << cut_block << " must be in [0, 16]";
    int stride = 2;
    for (const MobileNetV2Block& b : MobileNetV2Blocks(width_multiplier, cut_block)) stride *= b.stride;
    GP_CHECK(input_size > 0 && input_size % stride == 0 && input_size / stride == 16)
        << "mobilenet_v2 F_ae: input_size " << input_size << " / stride " << stride << " (cut_block " << cut_block
        << ") must give the 16 x 16 patch grid";
    GP_CHECK(bn_eps > 0) << "mobilenet_v2 F_ae: bn_eps " << bn_eps << " must be > 0";
    return;
  }
  if (type == "resnet") {
    GP_CHECK(embed_dim > 0) << "resnet F_ae: embed_dim " << embed_dim << " must be > 0";
    BackboneArchitecture().Check();
    return;
  }
  GP_CHECK(embed_dim > 0 && depth > 0 && num_heads > 0) << "ViT architecture: embed_dim " << embed_dim << ", depth "
                                                        << depth << ", num_heads " << num_heads << " must be > 0";
  GP_CHECK(embed_dim % num_heads == 0) << "ViT architecture: embed_dim " << embed_dim
                                       << " is not divisible by num_heads " << num_heads;
  GP_CHECK(patch_size > 0 && img_size >= patch_size && img_size % patch_size == 0)
      << "ViT architecture: img_size " << img_size << " must be a positive multiple of patch_size " << patch_size;
  GP_CHECK(ffn_hidden > 0) << "ViT architecture: ffn_hidden " << ffn_hidden << " must be > 0";
  GP_CHECK(ffn_layer == "mlp" || ffn_layer == "swiglu")
      << "ViT architecture: ffn_layer '" << ffn_layer << "' is not one of mlp, swiglu";
  GP_CHECK(layernorm_eps > 0) << "ViT architecture: layernorm_eps " << layernorm_eps << " must be > 0";
  GP_CHECK(interpolate_offset >= 0) << "ViT architecture: interpolate_offset " << interpolate_offset << " < 0";
  GP_CHECK(num_register_tokens == 0) << "ViT architecture: num_register_tokens " << num_register_tokens
                                     << " is not supported (GigaPose uses DINOv2 without registers)";
}

IstNetArchitecture AeNetArchitecture::BackboneArchitecture() const {
  IstNetArchitecture b;
  b.input_size = input_size;
  b.initial_dim = initial_dim;
  b.block_dims = block_dims;
  b.descriptor_size = embed_dim;
  b.bn_eps = bn_eps;
  return b;
}

AeNetArchitecture AeNetArchitecture::MobileNetV2(int embed_dim, int cut_block) {
  AeNetArchitecture a;
  a.type = "mobilenet_v2";
  a.embed_dim = embed_dim;
  a.cut_block = cut_block;
  a.width_multiplier = 1.0;
  a.bn_eps = 1e-3;  // keras_applications mobilenet_v2.py BatchNormalization(epsilon=1e-3)
  int stride = 2;
  for (const MobileNetV2Block& b : MobileNetV2Blocks(a.width_multiplier, cut_block)) stride *= b.stride;
  a.input_size = 16 * stride;  // 256 for blocks 6..12
  return a;
}

AeNetArchitecture AeNetArchitecture::Preset(const std::string& name) {
  AeNetArchitecture a;  // ViT-L/14 defaults
  if (name == "vit_l") return a;
  if (name == "mobilenet_v2") return MobileNetV2();
  if (name == "resnet_s") {
    a.type = "resnet";
    a.embed_dim = 192;
    return a;  // input_size 256, block_dims 32-64-96-192 (the struct defaults)
  }
  if (name == "vit_s") {
    a.embed_dim = 384, a.depth = 12, a.num_heads = 6, a.ffn_hidden = 1536;
  } else if (name == "vit_b") {
    a.embed_dim = 768, a.depth = 12, a.num_heads = 12, a.ffn_hidden = 3072;
  } else if (name == "vit_g") {
    // dinov2 vit_giant2: ffn_layer swiglufused, hidden (int(6144 * 2 / 3) + 7) // 8 * 8 = 4096.
    a.embed_dim = 1536, a.depth = 40, a.num_heads = 24, a.ffn_hidden = 4096, a.ffn_layer = "swiglu";
  } else if (name == "vit_tiny") {
    a.embed_dim = 96, a.depth = 3, a.num_heads = 3, a.ffn_hidden = 384;
  } else {
    GP_THROW() << "unknown F_ae preset '" << name
               << "' (known: vit_s, vit_b, vit_l, vit_g, vit_tiny, resnet_s, mobilenet_v2)";
  }
  return a;
}

std::vector<std::string> AeNetArchitecture::PresetNames() {
  return {"vit_tiny", "vit_s", "vit_b", "vit_l", "vit_g", "resnet_s", "mobilenet_v2"};
}

namespace {

// keras_applications mobilenet_v2.py _make_divisible(v, 8).
int MakeDivisible(double v, int divisor = 8) {
  int n = std::max(divisor, static_cast<int>(v + divisor / 2.0) / divisor * divisor);
  if (n < 0.9 * v) n += divisor;
  return n;
}

}  // namespace

int MobileNetV2StemChannels(double width_multiplier) { return MakeDivisible(32 * width_multiplier); }

std::vector<MobileNetV2Block> MobileNetV2Blocks(double width_multiplier, int cut_block) {
  // (filters, stride, expansion) of blocks 0..16 (keras_applications mobilenet_v2.py).
  static const int kBlocks[17][3] = {{16, 1, 1},  {24, 2, 6},  {24, 1, 6},  {32, 2, 6},  {32, 1, 6},  {32, 1, 6},
                                     {64, 2, 6},  {64, 1, 6},  {64, 1, 6},  {64, 1, 6},  {96, 1, 6},  {96, 1, 6},
                                     {96, 1, 6},  {160, 2, 6}, {160, 1, 6}, {160, 1, 6}, {320, 1, 6}};
  GP_CHECK(cut_block >= 0 && cut_block <= 16) << "MobileNetV2 cut_block " << cut_block << " must be in [0, 16]";
  std::vector<MobileNetV2Block> blocks;
  int in = MobileNetV2StemChannels(width_multiplier);
  for (int id = 0; id <= cut_block; ++id) {
    MobileNetV2Block b;
    b.id = id;
    b.prefix = id == 0 ? "expanded_conv_" : "block_" + std::to_string(id) + "_";
    b.in_channels = in;
    b.has_expand = id != 0;
    b.expanded_channels = kBlocks[id][2] * in;
    b.out_channels = MakeDivisible(static_cast<int>(kBlocks[id][0] * width_multiplier));
    b.stride = kBlocks[id][1];
    b.residual = b.stride == 1 && in == b.out_channels;
    blocks.push_back(b);
    in = b.out_channels;
  }
  return blocks;
}

void IstNetArchitecture::Check() const {
  GP_CHECK(input_dim > 0 && input_size > 0 && initial_dim > 0)
      << "ISTNet architecture: input_dim " << input_dim << ", input_size " << input_size << ", initial_dim "
      << initial_dim << " must be > 0";
  GP_CHECK(block_dims.size() == 4) << "ISTNet architecture: block_dims must have 4 entries, got " << block_dims.size();
  for (int d : block_dims) GP_CHECK(d > 0) << "ISTNet architecture: block dim " << d << " must be > 0";
  GP_CHECK(block_dims[0] == initial_dim) << "ISTNet architecture: block_dims[0] " << block_dims[0]
                                         << " must equal initial_dim " << initial_dim
                                         << " (layer1 has stride 1 and no shortcut convolution)";
  GP_CHECK(input_size % 16 == 0) << "ISTNet architecture: input_size " << input_size << " must be a multiple of 16";
  GP_CHECK(descriptor_size > 0 && hidden_dim > 0) << "ISTNet architecture: descriptor_size " << descriptor_size
                                                  << ", hidden_dim " << hidden_dim << " must be > 0";
  GP_CHECK(bn_eps > 0) << "ISTNet architecture: bn_eps " << bn_eps << " must be > 0";
}

void NetworkArchitecture::Check() const {
  GP_CHECK(has_ae || has_ist) << "network architecture has neither F_ae nor F_ist";
  if (has_ae) ae.Check();
  if (has_ist) ist.Check();
}

namespace {

// The JSON fields of each F_ae type besides "type", named once for ToJson and AeNetArchitectureFromJson (which
// reads them in this order). A is AeNetArchitecture or const AeNetArchitecture; visit(key, field).
template <typename A, typename Visit>
void VisitAeFields(A& a, const std::string& type, Visit&& visit) {
  visit("embed_dim", a.embed_dim);
  if (type == "mobilenet_v2") {
    visit("input_size", a.input_size);
    visit("width_multiplier", a.width_multiplier);
    visit("cut_block", a.cut_block);
    visit("bn_eps", a.bn_eps);
  } else if (type == "resnet") {
    visit("input_size", a.input_size);
    visit("initial_dim", a.initial_dim);
    visit("block_dims", a.block_dims);
    visit("bn_eps", a.bn_eps);
  } else {
    visit("depth", a.depth);
    visit("num_heads", a.num_heads);
    visit("patch_size", a.patch_size);
    visit("img_size", a.img_size);
    visit("ffn_hidden", a.ffn_hidden);
    visit("ffn_layer", a.ffn_layer);
    visit("layerscale", a.layerscale);
    visit("qkv_bias", a.qkv_bias);
    visit("ffn_bias", a.ffn_bias);
    visit("proj_bias", a.proj_bias);
    visit("layernorm_eps", a.layernorm_eps);
    visit("interpolate_offset", a.interpolate_offset);
    visit("num_register_tokens", a.num_register_tokens);
  }
}

// The JSON fields of F_ist besides "type", likewise.
template <typename A, typename Visit>
void VisitIstFields(A& a, Visit&& visit) {
  visit("input_dim", a.input_dim);
  visit("input_size", a.input_size);
  visit("initial_dim", a.initial_dim);
  visit("block_dims", a.block_dims);
  visit("descriptor_size", a.descriptor_size);
  visit("hidden_dim", a.hidden_dim);
  visit("use_tanh_act", a.use_tanh_act);
  visit("normalize_output", a.normalize_output);
  visit("bn_eps", a.bn_eps);
}

template <typename T>
void Read(const json& j, const char* section, const char* key, T* out) {
  GP_CHECK(j.is_object()) << "architecture section '" << section << "' is not a JSON object";
  auto it = j.find(key);
  GP_CHECK(it != j.end()) << "architecture section '" << section << "' has no field '" << key << "'";
  try {
    *out = it->get<T>();
  } catch (const std::exception& e) {
    GP_THROW() << "architecture field '" << section << "." << key << "' has the wrong type (" << it->dump()
               << "): " << e.what();
  }
}

}  // namespace

json ToJson(const AeNetArchitecture& a) {
  json j{{"type", a.type}};
  VisitAeFields(a, a.type, [&](const char* key, const auto& field) { j[key] = field; });
  return j;
}

json ToJson(const IstNetArchitecture& a) {
  json j{{"type", "gigapose_istnet_resnet"}};
  VisitIstFields(a, [&](const char* key, const auto& field) { j[key] = field; });
  return j;
}

json ToJson(const NetworkArchitecture& a) {
  json j = json::object();
  if (a.has_ae) j["ae"] = ToJson(a.ae);
  if (a.has_ist) j["ist"] = ToJson(a.ist);
  return j;
}

AeNetArchitecture AeNetArchitectureFromJson(const json& j) {
  AeNetArchitecture a;
  std::string type;
  Read(j, "ae", "type", &type);
  GP_CHECK(type == "dinov2_vit" || type == "resnet" || type == "mobilenet_v2")
      << "architecture 'ae.type' is '" << type << "', expected 'dinov2_vit', 'resnet' or 'mobilenet_v2'";
  if (type != "dinov2_vit") {  // the CNN types reject fields they do not use (a ViT section's extras are ignored)
    std::set<std::string> known = {"type"};
    VisitAeFields(a, type, [&](const char* key, const auto&) { known.insert(key); });
    for (const auto& item : j.items()) {
      GP_CHECK(known.count(item.key()))
          << "architecture section 'ae' (type " << type << ") has an unknown field '" << item.key() << "'";
    }
  }
  a.type = type;
  VisitAeFields(a, type, [&](const char* key, auto& field) { Read(j, "ae", key, &field); });
  a.Check();
  return a;
}

IstNetArchitecture IstNetArchitectureFromJson(const json& j) {
  IstNetArchitecture a;
  std::string type;
  Read(j, "ist", "type", &type);
  GP_CHECK(type == "gigapose_istnet_resnet") << "architecture 'ist.type' is '" << type
                                             << "', expected 'gigapose_istnet_resnet'";
  VisitIstFields(a, [&](const char* key, auto& field) { Read(j, "ist", key, &field); });
  a.Check();
  return a;
}

NetworkArchitecture NetworkArchitectureFromJson(const json& j) {
  GP_CHECK(j.is_object()) << "architecture is not a JSON object: " << j.dump();
  NetworkArchitecture a;
  a.has_ae = j.contains("ae");
  a.has_ist = j.contains("ist");
  if (a.has_ae) a.ae = AeNetArchitectureFromJson(j.at("ae"));
  if (a.has_ist) a.ist = IstNetArchitectureFromJson(j.at("ist"));
  for (const auto& item : j.items()) {
    GP_CHECK(item.key() == "ae" || item.key() == "ist") << "architecture has an unknown section '" << item.key() << "'";
  }
  a.Check();
  return a;
}

namespace {

void AddLinear(std::vector<TensorSpec>* out, const std::string& name, int64_t in, int64_t out_dim, bool bias) {
  out->push_back({name + ".weight", {out_dim, in}});
  if (bias) out->push_back({name + ".bias", {out_dim}});
}

void AddBatchNorm(std::vector<TensorSpec>* out, const std::string& name, int64_t c) {
  out->push_back({name + ".weight", {c}});
  out->push_back({name + ".bias", {c}});
  out->push_back({name + ".running_mean", {c}});
  out->push_back({name + ".running_var", {c}});
  out->push_back({name + ".num_batches_tracked", {}, "int64"});
}

int64_t CountFloats(const std::vector<TensorSpec>& specs) {
  int64_t n = 0;
  for (const TensorSpec& s : specs) {
    if (s.dtype != "float32") continue;
    int64_t k = 1;
    for (int64_t d : s.shape) k *= d;
    n += k;
  }
  return n;
}

}  // namespace

std::vector<TensorSpec> ExpectedTensors(const AeNetArchitecture& a) {
  a.Check();
  if (a.type == "mobilenet_v2") {  // Keras layer names under "trunk.", then the projection
    std::vector<TensorSpec> t;
    const int64_t stem = MobileNetV2StemChannels(a.width_multiplier);
    t.push_back({"trunk.Conv1.weight", {stem, 3, 3, 3}});
    AddBatchNorm(&t, "trunk.bn_Conv1", stem);
    int64_t last = stem;
    for (const MobileNetV2Block& b : MobileNetV2Blocks(a.width_multiplier, a.cut_block)) {
      const std::string p = "trunk." + b.prefix;
      if (b.has_expand) {
        t.push_back({p + "expand.weight", {b.expanded_channels, b.in_channels, 1, 1}});
        AddBatchNorm(&t, p + "expand_BN", b.expanded_channels);
      }
      t.push_back({p + "depthwise.weight", {b.expanded_channels, 1, 3, 3}});
      AddBatchNorm(&t, p + "depthwise_BN", b.expanded_channels);
      t.push_back({p + "project.weight", {b.out_channels, b.expanded_channels, 1, 1}});
      AddBatchNorm(&t, p + "project_BN", b.out_channels);
      last = b.out_channels;
    }
    t.push_back({"proj.weight", {a.embed_dim, last, 1, 1}});
    t.push_back({"proj.bias", {a.embed_dim}});
    return t;
  }
  if (!a.is_vit()) {  // the ISTNet backbone's tensors, under the same "backbone." names
    std::vector<TensorSpec> backbone;
    for (const TensorSpec& spec : ExpectedTensors(a.BackboneArchitecture())) {
      if (spec.name.rfind("backbone.", 0) == 0) backbone.push_back(spec);
    }
    return backbone;
  }
  const int64_t d = a.embed_dim, grid = a.pos_grid();
  std::vector<TensorSpec> t;
  t.push_back({"cls_token", {1, 1, d}});
  t.push_back({"pos_embed", {1, grid * grid + 1, d}});
  t.push_back({"mask_token", {1, d}});
  t.push_back({"patch_embed.proj.weight", {d, 3, a.patch_size, a.patch_size}});
  t.push_back({"patch_embed.proj.bias", {d}});
  for (int i = 0; i < a.depth; ++i) {
    const std::string b = "blocks." + std::to_string(i) + ".";
    t.push_back({b + "norm1.weight", {d}});
    t.push_back({b + "norm1.bias", {d}});
    AddLinear(&t, b + "attn.qkv", d, 3 * d, a.qkv_bias);
    AddLinear(&t, b + "attn.proj", d, d, a.proj_bias);
    if (a.layerscale) t.push_back({b + "ls1.gamma", {d}});
    t.push_back({b + "norm2.weight", {d}});
    t.push_back({b + "norm2.bias", {d}});
    if (a.ffn_layer == "mlp") {
      AddLinear(&t, b + "mlp.fc1", d, a.ffn_hidden, a.ffn_bias);
      AddLinear(&t, b + "mlp.fc2", a.ffn_hidden, d, a.ffn_bias);
    } else {
      AddLinear(&t, b + "mlp.w12", d, 2 * a.ffn_hidden, a.ffn_bias);
      AddLinear(&t, b + "mlp.w3", a.ffn_hidden, d, a.ffn_bias);
    }
    if (a.layerscale) t.push_back({b + "ls2.gamma", {d}});
  }
  t.push_back({"norm.weight", {d}});
  t.push_back({"norm.bias", {d}});
  return t;
}

std::vector<TensorSpec> ExpectedTensors(const IstNetArchitecture& a) {
  a.Check();
  std::vector<TensorSpec> t;
  t.push_back({"backbone.conv1.weight", {a.initial_dim, a.input_dim, 7, 7}});
  AddBatchNorm(&t, "backbone.bn1", a.initial_dim);
  int64_t in = a.initial_dim;
  for (int layer = 0; layer < 4; ++layer) {
    const int64_t dim = a.block_dims[layer];
    for (int block = 0; block < 2; ++block) {
      const std::string b = "backbone.layer" + std::to_string(layer + 1) + "." + std::to_string(block) + ".";
      const int64_t block_in = block == 0 ? in : dim;
      t.push_back({b + "conv1.weight", {dim, block_in, 3, 3}});
      t.push_back({b + "conv2.weight", {dim, dim, 3, 3}});
      AddBatchNorm(&t, b + "bn1", dim);
      AddBatchNorm(&t, b + "bn2", dim);
      if (block == 0 && layer > 0) {
        t.push_back({b + "downsample.0.weight", {dim, block_in, 1, 1}});
        AddBatchNorm(&t, b + "downsample.1", dim);
      }
    }
    in = dim;
  }
  t.push_back({"backbone.layer4_outconv.weight", {a.descriptor_size, a.block_dims[3], 1, 1}});
  for (const char* head : {"scale_predictor", "inplane_predictor"}) {
    const std::string h = std::string("regressor.") + head + ".";
    AddLinear(&t, h + "0", 2 * a.descriptor_size, 2 * a.hidden_dim, true);
    AddLinear(&t, h + "2", 2 * a.hidden_dim, a.hidden_dim, true);
    AddLinear(&t, h + "4", a.hidden_dim, std::string(head) == "scale_predictor" ? 1 : 2, true);
  }
  return t;
}

std::vector<TensorSpec> ExpectedTensors(const NetworkArchitecture& a) {
  std::vector<TensorSpec> all;
  if (a.has_ae) {
    for (TensorSpec s : ExpectedTensors(a.ae)) {
      s.name = "ae." + s.name;
      all.push_back(std::move(s));
    }
  }
  if (a.has_ist) {
    for (TensorSpec s : ExpectedTensors(a.ist)) {
      s.name = "ist." + s.name;
      all.push_back(std::move(s));
    }
  }
  return all;
}

int64_t NumParameters(const AeNetArchitecture& a) { return CountFloats(ExpectedTensors(a)); }
int64_t NumParameters(const IstNetArchitecture& a) { return CountFloats(ExpectedTensors(a)); }

double ForwardFlops(const AeNetArchitecture& a, int image_size) {
  if (a.type == "mobilenet_v2") {  // every convolution at input_size (BN, ReLU6, adds ignored)
    double hw = a.input_size / 2.0;
    const double stem = MobileNetV2StemChannels(a.width_multiplier);
    double flops = 2.0 * 3 * stem * 9 * hw * hw;
    double last = stem;
    for (const MobileNetV2Block& b : MobileNetV2Blocks(a.width_multiplier, a.cut_block)) {
      if (b.has_expand) flops += 2.0 * b.in_channels * b.expanded_channels * hw * hw;
      hw /= b.stride;
      flops += 2.0 * b.expanded_channels * 9 * hw * hw + 2.0 * b.expanded_channels * b.out_channels * hw * hw;
      last = b.out_channels;
    }
    return flops + 2.0 * last * a.embed_dim * hw * hw;
  }
  if (!a.is_vit()) return ForwardFlops(a.BackboneArchitecture());  // resized to input_size whatever image_size
  const double grid = image_size / a.patch_size;
  const double n = grid * grid + 1, d = a.embed_dim, h = a.ffn_hidden;
  double flops = 2.0 * grid * grid * d * 3.0 * a.patch_size * a.patch_size;  // patch embedding
  double block = 2.0 * n * d * 3.0 * d     // qkv
                 + 2.0 * 2.0 * n * n * d   // q k^T and attn v
                 + 2.0 * n * d * d;        // proj
  block += a.ffn_layer == "mlp" ? 2.0 * 2.0 * n * d * h : 2.0 * n * d * 3.0 * h;
  return flops + a.depth * block;
}

double ForwardFlops(const IstNetArchitecture& a) {
  auto conv = [](double cin, double cout, double k, double out_hw) { return 2.0 * cin * cout * k * k * out_hw * out_hw; };
  double hw = a.input_size / 2.0;
  double flops = conv(a.input_dim, a.initial_dim, 7, hw);
  double in = a.initial_dim;
  for (int layer = 0; layer < 4; ++layer) {
    const double dim = a.block_dims[layer];
    if (layer > 0) hw /= 2.0;
    for (int block = 0; block < 2; ++block) {
      const double block_in = block == 0 ? in : dim;
      flops += conv(block_in, dim, 3, hw) + conv(dim, dim, 3, hw);
      if (block == 0 && layer > 0) flops += conv(block_in, dim, 1, hw);
    }
    in = dim;
  }
  return flops + conv(a.block_dims[3], a.descriptor_size, 1, hw);
}

double RegressorFlopsPerPair(const IstNetArchitecture& a) {
  const double d2 = 2.0 * a.descriptor_size, h2 = 2.0 * a.hidden_dim, h = a.hidden_dim;
  return 2.0 * (2.0 * (d2 * h2 + h2 * h) + h * 1 + h * 2);
}

}  // namespace gigapose
