#include "gigapose/nn/weight_file.h"

#include <sstream>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

namespace {

std::string ShapeString(const std::vector<int64_t>& shape) {
  std::ostringstream s;
  s << "[";
  for (size_t i = 0; i < shape.size(); ++i) s << (i ? ", " : "") << shape[i];
  s << "]";
  return s.str();
}

std::string DtypeName(const torch::Tensor& t) {
  switch (t.scalar_type()) {
    case torch::kFloat32: return "float32";
    case torch::kInt64: return "int64";
    default: return std::string(c10::toString(t.scalar_type()));
  }
}

const c10::IValue& DictGet(const c10::impl::GenericDict& dict, const std::string& key, const std::string& path) {
  auto it = dict.find(c10::IValue(key));
  GP_CHECK(it != dict.end()) << "weight file '" << path << "' has no entry '" << key << "'";
  return it->value();
}

}  // namespace

void CheckTensorsMatchArchitecture(const std::map<std::string, torch::Tensor>& tensors,
                                   const NetworkArchitecture& architecture, const std::string& source) {
  std::set<std::string> expected_names;
  for (const TensorSpec& spec : ExpectedTensors(architecture)) {
    expected_names.insert(spec.name);
    auto it = tensors.find(spec.name);
    GP_CHECK(it != tensors.end()) << "weight file '" << source << "' is missing tensor '" << spec.name << "' (shape "
                                  << ShapeString(spec.shape) << ")";
    GP_CHECK(it->second.defined()) << "weight file '" << source << "': tensor '" << spec.name << "' is undefined";
    GP_CHECK(it->second.sizes().vec() == spec.shape)
        << "weight file '" << source << "': tensor '" << spec.name << "' has shape "
        << ShapeString(it->second.sizes().vec()) << ", the architecture needs " << ShapeString(spec.shape);
    GP_CHECK(DtypeName(it->second) == spec.dtype) << "weight file '" << source << "': tensor '" << spec.name
                                                  << "' has dtype " << DtypeName(it->second) << ", expected "
                                                  << spec.dtype;
  }
  for (const auto& item : tensors) {
    GP_CHECK(expected_names.count(item.first)) << "weight file '" << source << "' has an unexpected tensor '"
                                               << item.first << "' (shape " << ShapeString(item.second.sizes().vec())
                                               << ") that the architecture does not use";
  }
}

WeightFile ReadWeightFile(const std::string& path) {
  const std::vector<char> bytes = ReadBinaryFile(path);
  c10::IValue root;
  try {
    root = torch::pickle_load(bytes);
  } catch (const std::exception& e) {
    std::string what = e.what();
    if (what.size() > 300) what = what.substr(0, 300) + "...";
    GP_THROW() << "weight file '" << path << "' is not a readable torch pickle (truncated or corrupt?): " << what;
  }
  GP_CHECK(root.isGenericDict()) << "weight file '" << path << "' is not a plain dict (got " << root.tagKind() << ")";
  const c10::impl::GenericDict dict = root.toGenericDict();
  const c10::IValue& format = DictGet(dict, "format", path);
  GP_CHECK(format.isString() && format.toStringRef() == kWeightFileFormat)
      << "weight file '" << path << "' has format " << (format.isString() ? format.toStringRef() : format.tagKind())
      << ", expected '" << kWeightFileFormat << "'";
  const c10::IValue& version = DictGet(dict, "version", path);
  GP_CHECK(version.isInt()) << "weight file '" << path << "': 'version' is not an integer";
  GP_CHECK(version.toInt() == kWeightFileVersion) << "weight file '" << path << "' has unknown version "
                                                  << version.toInt() << " (this build reads version "
                                                  << kWeightFileVersion << ")";
  const c10::IValue& meta_value = DictGet(dict, "meta", path);
  GP_CHECK(meta_value.isString()) << "weight file '" << path << "': 'meta' is not a JSON string";
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(meta_value.toStringRef());
  } catch (const std::exception& e) {
    GP_THROW() << "weight file '" << path << "': 'meta' is not valid JSON: " << e.what();
  }
  GP_CHECK(meta.is_object() && meta.contains("architecture"))
      << "weight file '" << path << "': 'meta' has no 'architecture'";
  WeightFile weights;
  try {
    weights.architecture = NetworkArchitectureFromJson(meta.at("architecture"));
  } catch (const Error& e) {
    GP_THROW() << "weight file '" << path << "': " << e.what();
  }
  if (meta.contains("provenance")) weights.provenance = meta.at("provenance");
  const c10::IValue& tensors_value = DictGet(dict, "tensors", path);
  GP_CHECK(tensors_value.isGenericDict()) << "weight file '" << path << "': 'tensors' is not a plain dict";
  for (const auto& item : tensors_value.toGenericDict()) {
    GP_CHECK(item.key().isString()) << "weight file '" << path << "': a tensor name is not a string";
    const std::string name = item.key().toStringRef();
    GP_CHECK(item.value().isTensor()) << "weight file '" << path << "': entry '" << name << "' is not a tensor";
    weights.tensors[name] = item.value().toTensor().contiguous();
  }
  CheckTensorsMatchArchitecture(weights.tensors, weights.architecture, path);
  weights.hash = HashBytes(bytes.data(), bytes.size());
  return weights;
}

std::string WriteWeightFile(const std::string& path, const WeightFile& weights) {
  weights.architecture.Check();
  CheckTensorsMatchArchitecture(weights.tensors, weights.architecture, path);
  nlohmann::json meta = {{"architecture", ToJson(weights.architecture)}, {"provenance", weights.provenance}};
  c10::Dict<std::string, at::Tensor> tensors;
  for (const auto& item : weights.tensors) tensors.insert(item.first, item.second.detach().cpu().contiguous());
  c10::impl::GenericDict root(c10::StringType::get(), c10::AnyType::get());
  root.insert(std::string("format"), std::string(kWeightFileFormat));
  root.insert(std::string("version"), static_cast<int64_t>(kWeightFileVersion));
  root.insert(std::string("meta"), meta.dump());
  root.insert(std::string("tensors"), c10::IValue(tensors));
  const std::vector<char> bytes = torch::pickle_save(c10::IValue(root));
  WriteBinaryFile(path, bytes.data(), bytes.size());
  return HashBytes(bytes.data(), bytes.size());
}

void LoadModuleTensors(torch::nn::Module& module, const std::map<std::string, torch::Tensor>& tensors,
                       const std::string& prefix, const std::string& source, std::set<std::string>* consumed) {
  torch::NoGradGuard no_grad;
  auto copy = [&](const std::string& name, torch::Tensor& target) {
    const std::string key = prefix + name;
    auto it = tensors.find(key);
    GP_CHECK(it != tensors.end()) << "weight file '" << source << "' is missing tensor '" << key << "'";
    GP_CHECK(it->second.sizes() == target.sizes())
        << "weight file '" << source << "': tensor '" << key << "' has shape " << ShapeString(it->second.sizes().vec())
        << ", the network needs " << ShapeString(target.sizes().vec());
    target.copy_(it->second);
    if (consumed) consumed->insert(key);
  };
  for (auto& item : module.named_parameters(true)) copy(item.key(), item.value());
  for (auto& item : module.named_buffers(true)) copy(item.key(), item.value());
}

std::map<std::string, torch::Tensor> ModuleTensors(torch::nn::Module& module, const std::string& prefix) {
  std::map<std::string, torch::Tensor> out;
  for (const auto& item : module.named_parameters(true)) {
    out[prefix + item.key()] = item.value().detach().to(torch::kCPU, torch::kFloat32).contiguous().clone();
  }
  for (const auto& item : module.named_buffers(true)) {
    const torch::Tensor t = item.value().detach().cpu();
    // Module::to(dtype) also converts integer buffers (BatchNorm num_batches_tracked), so restore int64.
    const bool counter = item.key().size() >= 19 && item.key().substr(item.key().size() - 19) == "num_batches_tracked";
    out[prefix + item.key()] = t.to(counter ? torch::kInt64 : torch::kFloat32).contiguous().clone();
  }
  return out;
}

}  // namespace gigapose
