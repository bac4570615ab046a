#pragma once

// Test helpers for the nn layer's LibTorch tests (header-only; tests only).

#include <map>
#include <string>
#include <vector>

#include <caffe2/serialize/inline_container.h>
#include <torch/torch.h>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose::testing {

// A torch.save of a plain dict str -> Tensor as a map (non-tensor values skipped).
inline std::map<std::string, torch::Tensor> LoadTensorDict(const std::string& path) {
  const std::vector<char> bytes = ReadBinaryFile(path);
  const c10::IValue value = torch::pickle_load(bytes);
  GP_CHECK(value.isGenericDict()) << "'" << path << "' is not a plain dict";
  std::map<std::string, torch::Tensor> out;
  for (const auto& item : value.toGenericDict()) {
    if (item.value().isTensor()) out[item.key().toStringRef()] = item.value().toTensor();
  }
  return out;
}

// Entries "state.<name>" -> "<prefix><name>".
inline std::map<std::string, torch::Tensor> StateTensors(const std::map<std::string, torch::Tensor>& fixture,
                                                         const std::string& prefix) {
  std::map<std::string, torch::Tensor> out;
  for (const auto& item : fixture) {
    if (item.first.rfind("state.", 0) == 0) out[prefix + item.first.substr(6)] = item.second;
  }
  return out;
}

inline double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  GP_CHECK(a.sizes() == b.sizes()) << "shape " << a.sizes() << " vs " << b.sizes();
  if (a.numel() == 0) return 0.0;
  return (a.to(torch::kFloat64) - b.to(torch::kFloat64)).abs().max().item<double>();
}

// The records of a torch zip archive, by name without the archive folder ("data.pkl", "data/0", "version").
inline std::map<std::string, std::string> ZipRecords(const std::string& path) {
  caffe2::serialize::PyTorchStreamReader reader(path);
  std::map<std::string, std::string> records;
  for (const std::string& name : reader.getAllRecords()) {
    auto [data, size] = reader.getRecord(name);
    records[name] = std::string(static_cast<const char*>(data.get()), size);
  }
  return records;
}

// A torch zip archive holding `pickle` as data.pkl and each of `tensor_records` as data/<key>, laid out as
// torch::pickle_save does (PyTorchStreamWriter).
inline std::vector<char> TorchZip(const std::string& pickle, const std::map<std::string, std::string>& tensor_records) {
  std::vector<char> zip;
  caffe2::serialize::PyTorchStreamWriter writer([&](const void* data, size_t n) -> size_t {
    zip.insert(zip.end(), static_cast<const char*>(data), static_cast<const char*>(data) + n);
    return n;
  });
  writer.writeRecord("data.pkl", pickle.data(), pickle.size());
  for (const auto& [key, bytes] : tensor_records) writer.writeRecord("data/" + key, bytes.data(), bytes.size());
  writer.writeEndOfFile();
  return zip;
}

}  // namespace gigapose::testing
