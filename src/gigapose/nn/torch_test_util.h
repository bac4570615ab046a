#pragma once

// Test helpers for the nn layer's LibTorch tests (header-only; tests only).

#include <map>
#include <string>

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

}  // namespace gigapose::testing
