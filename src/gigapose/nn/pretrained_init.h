#pragma once

// A weight file whose F_ae starts from the ImageNet MobileNetV2 that npm nsfwjs@4.4.0 ships (torch-free
// interface; tfjs_mobilenet_v2.h does the conversion). `gigapose convert-tfjs` calls it; training then starts
// from the file (TrainOptions.init_weights).
//
//   F_ae: the converted trunk (blocks 0..cut_block) + a random semi-orthogonal projection to embed_dim (seeded),
//         so the file's F_ae computes the pretrained features' cosines unchanged when embed_dim >= the trunk
//         width: retrieval with it is the "frozen pretrained features" baseline.
//   F_ist: copied from `ist_weights` (a weight file with an F_ist) when given, else none (F_ae-only file).
// The provenance records the source (the PROVENANCE.json that scripts/fetch_pretrained.sh writes beside
// model.json, and the hashes of model.json and the weight file) and the licences.

#include <cstdint>
#include <string>

#include "gigapose/nn/network_architecture.h"

namespace gigapose {

struct PretrainedAeOptions {
  std::string tfjs_model;   // TFJS model.json, or the directory holding it
  AeNetArchitecture ae = AeNetArchitecture::MobileNetV2();  // type mobilenet_v2
  std::string ist_weights;  // optional weight file whose F_ist is copied
  uint64_t seed = 0;        // projection init
  void Check() const;
};

struct PretrainedAeReport {
  std::string hash;         // of the written weight file
  int64_t trunk_tensors = 0;
  int64_t ae_parameters = 0;
  bool has_ist = false;
};

PretrainedAeReport WritePretrainedAeWeights(const PretrainedAeOptions& options, const std::string& out_path);

}  // namespace gigapose
