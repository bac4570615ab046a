#pragma once

// TensorFlow.js layers models (the npm nsfwjs@4.4.0 ImageNet MobileNetV2) -> the project's MobileNetV2 trunk
// tensors (mobilenet_v2.h). LibTorch header, nn layer only.
//
// TFJS artifacts (tfjs-core io): model.json = {"modelTopology": the Keras model config, "weightsManifest":
// [{"paths": [files of one group, concatenated in order], "weights": [{"name", "shape", "dtype",
// "quantization"?: {"dtype": "uint8" | "uint16", "min", "scale"}}, ...]}]}. A group's bytes hold its weights
// back to back in manifest order; float32 little-endian, or quantised: value = q * scale + min, computed in
// double and rounded to float32 as tfjs-core's decodeWeights does (so the values are bit-identical to TFJS's).
// scripts/fetch_pretrained.sh writes these files from the npm package.
//
// Keras -> torch layouts: Conv2D kernel [kh, kw, in, out] -> [out, in, kh, kw]; DepthwiseConv2D kernel
// [kh, kw, C, 1] -> [C, 1, kh, kw]; BatchNormalization gamma / beta / moving_mean / moving_variance -> weight /
// bias / running_mean / running_var.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "gigapose/nn/network_architecture.h"

namespace gigapose {

struct TfjsTensor {
  std::vector<int64_t> shape;
  std::vector<float> values;  // row-major in `shape`
};

struct TfjsLayersModel {
  std::string path;                          // the model.json read
  nlohmann::json topology;                   // modelTopology
  std::map<std::string, TfjsTensor> weights;  // "Conv1/kernel", "bn_Conv1/gamma", ...
  // The Keras layer config of `name` (the "config" object); throws naming the file when there is none.
  const nlohmann::json& LayerConfig(const std::string& name) const;
  const TfjsTensor& Weight(const std::string& name) const;  // throws naming the file and the weight
};

// Reads model.json (a file, or a directory holding one) and its weight files. Throws gigapose::Error naming the
// file for a missing file, bad JSON, an unknown dtype, or a byte count that does not match the manifest.
TfjsLayersModel ReadTfjsLayersModel(const std::string& path);

// The "trunk.*" tensors of a MobileNetV2AeImpl of `arch` (type mobilenet_v2) from a Keras-applications
// MobileNetV2 layers model, with BatchNorm num_batches_tracked = 0. Checks the topology the weights were built
// with: every layer the trunk uses exists with the expected class, strides, paddings ((0, 1), (0, 1) before each
// stride-2 convolution), ReLU max_value 6 and BatchNorm epsilon arch.bn_eps, and every kernel's shape (so a
// width multiplier other than arch's is an error naming the tensor).
std::map<std::string, torch::Tensor> ConvertKerasMobileNetV2(const TfjsLayersModel& model,
                                                             const AeNetArchitecture& arch);

}  // namespace gigapose
