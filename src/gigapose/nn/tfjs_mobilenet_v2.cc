#include "gigapose/nn/tfjs_mobilenet_v2.h"

#include <cstring>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

using nlohmann::json;

namespace {

std::string DirName(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? "." : path.substr(0, slash);
}

// Bytes per element of a stored dtype.
int StoredBytes(const std::string& dtype) {
  if (dtype == "uint8") return 1;
  if (dtype == "uint16") return 2;
  if (dtype == "float32") return 4;
  return 0;
}

}  // namespace

const json& TfjsLayersModel::LayerConfig(const std::string& name) const {
  const json* config = topology.contains("model_config") ? &topology["model_config"]["config"] : &topology["config"];
  GP_CHECK(config->is_object() && config->contains("layers")) << "TFJS model '" << path << "' has no layer list";
  for (const json& layer : (*config)["layers"]) {
    if (layer.value("name", "") == name) return layer;
  }
  GP_THROW() << "TFJS model '" << path << "' has no layer '" << name << "'";
}

const TfjsTensor& TfjsLayersModel::Weight(const std::string& name) const {
  auto it = weights.find(name);
  GP_CHECK(it != weights.end()) << "TFJS model '" << path << "' has no weight '" << name << "'";
  return it->second;
}

TfjsLayersModel ReadTfjsLayersModel(const std::string& path_in) {
  const std::string path = DirExists(path_in) ? JoinPaths(path_in, "model.json") : path_in;
  GP_CHECK(FileExists(path)) << "TFJS model '" << path << "' does not exist (scripts/fetch_pretrained.sh writes it)";
  TfjsLayersModel model;
  model.path = path;
  const json j = ReadJsonFile(path);
  GP_CHECK(j.is_object() && j.contains("modelTopology") && j.contains("weightsManifest") &&
           j["weightsManifest"].is_array())
      << "'" << path << "' is not a TFJS model.json (no modelTopology / weightsManifest)";
  model.topology = j["modelTopology"];
  for (const json& group : j["weightsManifest"]) {
    std::vector<char> bytes;
    for (const json& file : group.at("paths")) {
      const std::string bin = JoinPaths(DirName(path), file.get<std::string>());
      GP_CHECK(FileExists(bin)) << "TFJS model '" << path << "': weight file '" << bin << "' does not exist";
      const std::vector<char> part = ReadBinaryFile(bin);
      bytes.insert(bytes.end(), part.begin(), part.end());
    }
    size_t offset = 0;
    for (const json& w : group.at("weights")) {
      const std::string name = w.at("name").get<std::string>();
      TfjsTensor tensor;
      tensor.shape = w.at("shape").get<std::vector<int64_t>>();
      int64_t n = 1;
      for (int64_t d : tensor.shape) {
        GP_CHECK(d >= 0) << "TFJS model '" << path << "': weight '" << name << "' has a negative dimension";
        n *= d;
      }
      const std::string dtype = w.at("dtype").get<std::string>();
      GP_CHECK(dtype == "float32") << "TFJS model '" << path << "': weight '" << name << "' has dtype '" << dtype
                                   << "' (only float32 weights are supported)";
      const bool quantized = w.contains("quantization");
      const std::string stored = quantized ? w["quantization"].at("dtype").get<std::string>() : dtype;
      const int size = StoredBytes(stored);
      GP_CHECK(size > 0 && (!quantized || stored != "float32"))
          << "TFJS model '" << path << "': weight '" << name << "' has an unsupported stored dtype '" << stored << "'";
      GP_CHECK(offset + static_cast<size_t>(n) * size <= bytes.size())
          << "TFJS model '" << path << "': the weight files end inside weight '" << name << "' (" << bytes.size()
          << " bytes for the group)";
      tensor.values.resize(n);
      const unsigned char* p = reinterpret_cast<const unsigned char*>(bytes.data()) + offset;
      if (quantized) {
        const double scale = w["quantization"].at("scale").get<double>();
        const double min = w["quantization"].at("min").get<double>();
        for (int64_t i = 0; i < n; ++i) {
          const unsigned q = size == 1 ? p[i] : static_cast<unsigned>(p[2 * i]) | (static_cast<unsigned>(p[2 * i + 1]) << 8);
          tensor.values[i] = static_cast<float>(q * scale + min);
        }
      } else {
        std::memcpy(tensor.values.data(), p, static_cast<size_t>(n) * 4);  // little-endian hosts only
      }
      offset += static_cast<size_t>(n) * size;
      GP_CHECK(model.weights.emplace(name, std::move(tensor)).second)
          << "TFJS model '" << path << "': weight '" << name << "' appears twice";
    }
    GP_CHECK(offset == bytes.size()) << "TFJS model '" << path << "': a weight group has " << bytes.size()
                                     << " bytes, its manifest describes " << offset;
  }
  return model;
}

namespace {

class KerasConverter {
 public:
  KerasConverter(const TfjsLayersModel& model, const AeNetArchitecture& arch) : model_(model), arch_(arch) {}

  void CheckLayer(const std::string& name, const std::string& class_name) const {
    const json& layer = model_.LayerConfig(name);
    GP_CHECK(layer.value("class_name", "") == class_name)
        << "TFJS model '" << model_.path << "': layer '" << name << "' is a " << layer.value("class_name", "?")
        << ", expected " << class_name;
  }
  const json& Config(const std::string& name) const { return model_.LayerConfig(name).at("config"); }

  void CheckPad(const std::string& name) const {
    CheckLayer(name, "ZeroPadding2D");
    const json expected = json::array({json::array({0, 1}), json::array({0, 1})});
    GP_CHECK(Config(name).at("padding") == expected)
        << "TFJS model '" << model_.path << "': layer '" << name << "' pads " << Config(name).at("padding").dump()
        << ", the trunk pads [[0,1],[0,1]] (one row at the bottom, one column at the right)";
  }
  void CheckRelu6(const std::string& name) const {
    CheckLayer(name, "ReLU");
    const json& c = Config(name);
    GP_CHECK(c.contains("max_value") && c["max_value"].get<double>() == 6.0)
        << "TFJS model '" << model_.path << "': layer '" << name << "' is not a ReLU6";
  }
  void CheckStrides(const std::string& name, int stride, const std::string& padding) const {
    const json& c = Config(name);
    GP_CHECK(c.at("strides") == json::array({stride, stride}) && c.at("padding") == padding)
        << "TFJS model '" << model_.path << "': layer '" << name << "' has strides " << c.at("strides").dump()
        << " and padding " << c.at("padding").dump() << ", expected [" << stride << "," << stride << "] and "
        << padding;
  }

  // Conv2D kernel [kh, kw, in, out] -> [out, in, kh, kw]; DepthwiseConv2D [kh, kw, C, 1] -> [C, 1, kh, kw].
  void Conv(const std::string& layer, const std::string& to, bool depthwise, const std::vector<int64_t>& shape) {
    CheckLayer(layer, depthwise ? "DepthwiseConv2D" : "Conv2D");
    const TfjsTensor& k = model_.Weight(layer + (depthwise ? "/depthwise_kernel" : "/kernel"));
    GP_CHECK(k.shape.size() == 4) << "TFJS model '" << model_.path << "': kernel of '" << layer << "' is not 4-D";
    torch::Tensor hwio = torch::from_blob(const_cast<float*>(k.values.data()), k.shape, torch::kFloat32).clone();
    torch::Tensor w = depthwise ? hwio.permute({2, 3, 0, 1}) : hwio.permute({3, 2, 0, 1});
    GP_CHECK(w.sizes().vec() == shape) << "TFJS model '" << model_.path << "': kernel of '" << layer << "' has shape "
                                       << w.sizes() << " in torch layout, the trunk (width_multiplier "
                                       << arch_.width_multiplier << ") needs " << torch::IntArrayRef(shape);
    out_[to + ".weight"] = w.contiguous();
  }

  void BatchNorm(const std::string& layer, const std::string& to, int64_t channels) {
    CheckLayer(layer, "BatchNormalization");
    const double eps = Config(layer).at("epsilon").get<double>();
    GP_CHECK(std::abs(eps - arch_.bn_eps) <= 1e-9 * std::abs(eps))
        << "TFJS model '" << model_.path << "': BatchNorm '" << layer << "' has epsilon " << eps
        << ", the architecture says bn_eps " << arch_.bn_eps;
    const std::pair<const char*, const char*> names[4] = {
        {"gamma", "weight"}, {"beta", "bias"}, {"moving_mean", "running_mean"}, {"moving_variance", "running_var"}};
    for (const auto& [keras, torch_name] : names) {
      const TfjsTensor& t = model_.Weight(layer + "/" + keras);
      GP_CHECK(t.shape == std::vector<int64_t>{channels})
          << "TFJS model '" << model_.path << "': '" << layer << "/" << keras << "' has " << t.values.size()
          << " values, the trunk needs " << channels;
      out_[to + "." + torch_name] = torch::tensor(t.values);
    }
    out_[to + ".num_batches_tracked"] = torch::zeros({}, torch::kInt64);
  }

  std::map<std::string, torch::Tensor> Run() {
    const int64_t stem = MobileNetV2StemChannels(arch_.width_multiplier);
    CheckPad("Conv1_pad");
    CheckStrides("Conv1", 2, "valid");
    Conv("Conv1", "trunk.Conv1", false, {stem, 3, 3, 3});
    BatchNorm("bn_Conv1", "trunk.bn_Conv1", stem);
    CheckRelu6("Conv1_relu");
    for (const MobileNetV2Block& b : MobileNetV2Blocks(arch_.width_multiplier, arch_.cut_block)) {
      const std::string k = b.prefix, t = "trunk." + b.prefix;
      const int64_t e = b.expanded_channels;
      if (b.has_expand) {
        Conv(k + "expand", t + "expand", false, {e, b.in_channels, 1, 1});
        BatchNorm(k + "expand_BN", t + "expand_BN", e);
        CheckRelu6(k + "expand_relu");
      }
      if (b.stride == 2) CheckPad(k + "pad");
      CheckStrides(k + "depthwise", b.stride, b.stride == 1 ? "same" : "valid");
      Conv(k + "depthwise", t + "depthwise", true, {e, 1, 3, 3});
      BatchNorm(k + "depthwise_BN", t + "depthwise_BN", e);
      CheckRelu6(k + "depthwise_relu");
      Conv(k + "project", t + "project", false, {b.out_channels, e, 1, 1});
      BatchNorm(k + "project_BN", t + "project_BN", b.out_channels);
      if (b.residual) CheckLayer(k + "add", "Add");
    }
    return std::move(out_);
  }

 private:
  const TfjsLayersModel& model_;
  const AeNetArchitecture& arch_;
  std::map<std::string, torch::Tensor> out_;
};

}  // namespace

std::map<std::string, torch::Tensor> ConvertKerasMobileNetV2(const TfjsLayersModel& model,
                                                             const AeNetArchitecture& arch) {
  arch.Check();
  GP_CHECK(arch.type == "mobilenet_v2") << "ConvertKerasMobileNetV2 needs an F_ae of type mobilenet_v2, got "
                                        << arch.type;
  return KerasConverter(model, arch).Run();
}

}  // namespace gigapose
