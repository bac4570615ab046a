#include "gigapose/nn/pt_fixture.h"

#include <torch/torch.h>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

double FixtureTensor::scalar() const {
  GP_CHECK(values.size() == 1) << "fixture tensor is not a scalar (" << values.size() << " values)";
  return values[0];
}

std::vector<float> FixtureTensor::AsFloat() const { return std::vector<float>(values.begin(), values.end()); }

std::vector<int64_t> FixtureTensor::AsInt64() const {
  std::vector<int64_t> out(values.size());
  for (size_t i = 0; i < values.size(); ++i) out[i] = static_cast<int64_t>(values[i]);
  return out;
}

PtFixture PtFixture::Load(const std::string& path) {
  const std::vector<char> bytes = ReadBinaryFile(path);
  PtFixture fixture;
  fixture.path_ = path;
  c10::IValue value;
  try {
    value = torch::pickle_load(bytes);
  } catch (const std::exception& e) {
    GP_THROW() << "cannot read torch file '" << path << "': " << e.what();
  }
  GP_CHECK(value.isGenericDict()) << "'" << path << "' is not a torch.save of a plain dict";
  for (const auto& item : value.toGenericDict()) {
    const std::string key = item.key().toStringRef();
    if (!item.value().isTensor()) continue;
    torch::Tensor tensor = item.value().toTensor().contiguous();
    FixtureTensor out;
    out.shape = tensor.sizes().vec();
    out.dtype = std::string(c10::toString(tensor.scalar_type()));
    for (auto& c : out.dtype) c = static_cast<char>(std::tolower(c));
    if (out.dtype == "float") out.dtype = "float32";
    if (out.dtype == "double") out.dtype = "float64";
    if (out.dtype == "long") out.dtype = "int64";
    if (out.dtype == "byte") out.dtype = "uint8";
    const torch::Tensor as_double = tensor.to(torch::kFloat64).contiguous();
    out.values.assign(as_double.data_ptr<double>(), as_double.data_ptr<double>() + as_double.numel());
    fixture.tensors_.emplace(key, std::move(out));
  }
  return fixture;
}

const FixtureTensor& PtFixture::Get(const std::string& key) const {
  auto it = tensors_.find(key);
  GP_CHECK(it != tensors_.end()) << "fixture '" << path_ << "' has no key '" << key << "'";
  return it->second;
}

std::vector<std::string> PtFixture::Keys() const {
  std::vector<std::string> keys;
  for (const auto& item : tensors_) keys.push_back(item.first);
  return keys;
}

}  // namespace gigapose
