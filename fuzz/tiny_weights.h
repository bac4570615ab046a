#pragma once

// The smallest valid weight files (nn/weight_file.h), made with the library: two architectures, a ViT F_ae alone
// (embed_dim 2, one block, a 14 px image) and an ISTNet F_ist alone (every width 1), every tensor zero. The zip
// helpers (ZipRecords, TorchZip) are the nn tests' (gigapose/nn/torch_test_util.h).

#include <string>
#include <vector>

#include "gigapose/nn/torch_test_util.h"
#include "gigapose/nn/weight_file.h"

namespace gigapose::fuzz {

inline NetworkArchitecture TinyArchitecture(const std::string& kind) {
  NetworkArchitecture a;
  if (kind == "vit") {
    a.has_ist = false;
    a.ae = AeNetArchitecture::Preset("vit_tiny");
    a.ae.embed_dim = 2;
    a.ae.depth = 1;
    a.ae.num_heads = 1;
    a.ae.img_size = 14;
    a.ae.ffn_hidden = 2;
  } else {
    a.has_ae = false;
    a.ist.initial_dim = 1;
    a.ist.block_dims = {1, 1, 1, 1};
    a.ist.descriptor_size = 1;
    a.ist.hidden_dim = 1;
    a.ist.input_size = 16;
  }
  a.Check();
  return a;
}

inline WeightFile TinyWeights(const std::string& kind) {
  WeightFile w;
  w.architecture = TinyArchitecture(kind);
  w.provenance = {{"source", "fuzz seed"}};
  for (const TensorSpec& spec : ExpectedTensors(w.architecture)) {
    w.tensors[spec.name] = torch::zeros(spec.shape, spec.dtype == "int64" ? torch::kInt64 : torch::kFloat32);
  }
  return w;
}

}  // namespace gigapose::fuzz
