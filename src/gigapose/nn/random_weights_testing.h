#pragma once

// Test helper (header-only, tests only): small random-initialised networks written as a weight file, for tests of
// the production path's plumbing (not its accuracy). Torch-free, like gigapose_networks.h.

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "gigapose/nn/gigapose_networks.h"

namespace gigapose::testing {

// F_ae: the vit_tiny preset (D 96, depth 3); F_ist: widths 16-24-32-48, descriptor 32, heads 32.
inline NetworkArchitecture TinyNetworkArchitecture() {
  NetworkArchitecture arch;
  arch.ae = AeNetArchitecture::Preset("vit_tiny");
  arch.ist.initial_dim = 16;
  arch.ist.block_dims = {16, 24, 32, 48};
  arch.ist.descriptor_size = 32;
  arch.ist.hidden_dim = 32;
  return arch;
}

// Writes TinyNetworkArchitecture() with weights initialised from `seed` to `path` and returns `path`.
inline std::string WriteTinyRandomWeights(const std::string& path, uint64_t seed = 3) {
  GigaPoseNetworks::CreateRandom(TinyNetworkArchitecture(), NetworkOptions(), seed)
      ->Save(path, nlohmann::json{{"source", "test"}});
  return path;
}

}  // namespace gigapose::testing
