#pragma once

// The project's network weight file (LibTorch header, nn layer only).
//
// Format: a torch pickle (torch.save / torch::pickle_save, zip container) of a plain dict
//   {"format": "gigapose-weights",           // str
//    "version": 1,                            // int
//    "meta": "<JSON string>",                 // {"architecture": {"ae": {...}, "ist": {...}}, "provenance": {...}}
//    "tensors": {name: tensor}}               // plain dict (an OrderedDict does not load in LibTorch 1.13)
// Tensor names are the official state-dict names with the prefix "ae." (DINOv2, e.g.
// "ae.blocks.0.attn.qkv.weight") or "ist." (ISTNet, e.g. "ist.backbone.conv1.weight"); the architecture
// (network_architecture.h JSON) fixes the exact set of names, shapes and dtypes (ExpectedTensors()).
// python/convert_checkpoint.py writes it from the official gigaPose_v1.ckpt.

#include <map>
#include <set>
#include <string>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "gigapose/nn/network_architecture.h"

namespace gigapose {

inline constexpr const char* kWeightFileFormat = "gigapose-weights";
inline constexpr int kWeightFileVersion = 1;

struct WeightFile {
  NetworkArchitecture architecture;
  nlohmann::json provenance = nlohmann::json::object();  // free-form (source checkpoint, converter, ...)
  std::map<std::string, torch::Tensor> tensors;          // "ae.*" / "ist.*", CPU, contiguous
  std::string hash;                                      // FNV-1a of the file bytes (empty before saving)
};

// Reads and validates a weight file: format, version, meta JSON, architecture, and the tensor set against
// ExpectedTensors(architecture) (a missing, extra, mis-shaped or wrongly typed tensor is an error).
// Every error is a gigapose::Error naming the file (and the tensor / field).
WeightFile ReadWeightFile(const std::string& path);

// Validates the tensors against the architecture (same checks as the reader) and writes the file
// atomically. Returns the hash of the written bytes.
std::string WriteWeightFile(const std::string& path, const WeightFile& weights);

// Checks `tensors` against ExpectedTensors(architecture); `source` names the file in messages.
void CheckTensorsMatchArchitecture(const std::map<std::string, torch::Tensor>& tensors,
                                   const NetworkArchitecture& architecture, const std::string& source);

// Copies tensors[prefix + name] into every parameter and buffer `name` of `module` (no grad). Throws naming
// `source` and the tensor when one is missing or has another shape; records the consumed names.
void LoadModuleTensors(torch::nn::Module& module, const std::map<std::string, torch::Tensor>& tensors,
                       const std::string& prefix, const std::string& source, std::set<std::string>* consumed);

// The module's parameters and buffers as prefix + name -> tensor (detached float32/int64 CPU copies).
std::map<std::string, torch::Tensor> ModuleTensors(torch::nn::Module& module, const std::string& prefix);

}  // namespace gigapose
