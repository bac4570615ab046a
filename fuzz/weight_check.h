#pragma once

// What a weight-file target checks on a file that was read: every tensor's bytes can be read (ASan reports a
// tensor whose storage is smaller than its shape), and the reader's hash is set.

#include "fuzz_common.h"
#include "gigapose/nn/weight_file.h"

namespace gigapose::fuzz {

inline void TouchTensors(const WeightFile& weights) {
  if (weights.hash.empty()) Fail("a weight file was read without its hash");
  volatile unsigned char sum = 0;
  for (const auto& [name, tensor] : weights.tensors) {
    if (!tensor.is_contiguous()) Fail("tensor '" + name + "' is not contiguous");
    const auto* bytes = static_cast<const unsigned char*>(tensor.data_ptr());
    const size_t n = static_cast<size_t>(tensor.numel()) * tensor.element_size();
    for (size_t i = 0; i < n; ++i) sum = sum + bytes[i];
  }
}

}  // namespace gigapose::fuzz
