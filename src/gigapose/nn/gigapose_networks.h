#pragma once

// GigaPose's two networks behind a torch-free interface, for the upper layers (retrieval, pipeline, exe),
// which must not include LibTorch headers.
//
//   F_ae  (DINOv2 ViT, nn/ae_net.h): 224x224 crop -> D x 16 x 16 patch features, L2-normalised per patch.
//   F_ist (ISTNet, nn/ist_net.h):    224x224 crop -> 256 x 16 x 16 features (unnormalised), and the
//         Regressor: (query feature, template feature) at a patch pair -> relative scale and (cos, sin).
//
// Usage:
//   NetworkOptions options;                   // cpu, fp32, batch 8, all cores
//   auto nets = GigaPoseNetworks::Load("gigapose_v1.gpw", options);
//   PreparedCrop crop = PrepareCrop(rgb, mask, box);          // nn/preprocess.h
//   Features q_ae = nets->AeFeatures(crop.chw.data(), 1);      // 1 x D x 16 x 16
//   Features q_ist = nets->IstFeatures(crop.chw.data(), 1);    // 1 x 256 x 16 x 16
//   nets->RegressInference(q_ist, 0, template_ist, k, &matches);   // matches[i].scale / cos / sin
//
// Inputs are CLIP-normalised RGB crops of exactly kCropSize^2 pixels (geometry/patch_grid.h), either as contiguous float
// CHW arrays (n x 3 x 224 x 224) or as CV_32FC3 HWC cv::Mats. Calls from several threads are serialised
// internally; RunConcurrently runs several calls side by side.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>
#include <opencv2/core.hpp>

#include "gigapose/geometry/patch_grid.h"
#include "gigapose/nn/network_architecture.h"

namespace gigapose {


struct NetworkOptions {
  std::string device = "cpu";  // "cpu" or "cuda" (needs a CUDA build of LibTorch)
  bool bf16 = false;           // run in bfloat16 (c10::InferenceMode + module.to(kBFloat16)); outputs stay float32
  // A weight file may recommend its inference precision (provenance "inference_dtype": "bf16", set for the
  // shipped model after measuring that bf16 holds its accuracy; converted official checkpoints have none and
  // run fp32 as the reference does). Load() follows it unless force_fp32 is set.
  bool force_fp32 = false;
  // Images per forward pass (the reference uses chunks of 64), capped by the network's own preference
  // (AeNetworkImpl::PreferredBatchSize: MobileNetV2's depthwise layers get slower per image in larger batches).
  int batch_size = 8;
  int num_threads = 0;         // intra-op threads (at::set_num_threads); 0 = all cores (torch starts with 1 here)
  // Inter-op parallelism on the CPU with num_threads >= 2 (not in the reference; the outputs are the same): one
  // worker thread per intra-op thread, each with one intra-op thread. A call of n >= 2 images gives each worker
  // a contiguous share of them, and RunConcurrently runs independent calls side by side. These small networks'
  // forwards of one or two images do not get faster with more intra-op threads; two single-threaded ones at
  // once take the time of one (docs/BENCHMARKS.md "Session 18"). Each side-by-side section waits for its slowest
  // worker, so on a machine busy with other work it gains less or loses. false: every forward on the calling
  // thread over all num_threads.
  bool inter_op = true;
  // Convolution weights and inputs in channels-last (NHWC) memory, oneDNN's own layout on the CPU, instead of
  // PyTorch's default NCHW: the same kernels without a layout reorder around every convolution (measured 1.5-1.8x
  // faster for the default model's F_ae / F_ist with identical outputs, docs/BENCHMARKS.md). Outputs are NCHW
  // either way. --nchw turns it off for comparison.
  bool channels_last = true;
  // float32 linear layers (the ViT's) through oneDNN's sgemm instead of LibTorch's BLAS (Debian: OpenBLAS, whose
  // speed depends on its CPU detection). Process-wide: the last networks created set it. --torch-linear turns it
  // off for comparison.
  bool dnnl_linear = true;
  void Check() const;
};

// n maps of c x h x w float32, row-major (n, c, h, w).
struct Features {
  int n = 0, c = 0, h = 0, w = 0;
  std::vector<float> data;

  size_t map_size() const { return static_cast<size_t>(c) * h * w; }
  const float* map(int i) const { return data.data() + static_cast<size_t>(i) * map_size(); }
  // Feature vector (c floats, stride h*w) of map i at patch (x, y): element k is map(i)[k*h*w + y*w + x].
  float at(int i, int k, int y, int x) const { return map(i)[(static_cast<size_t>(k) * h + y) * w + x]; }
};

// One regression of RegressInferenceBatch: a query and a template F_ist map (descriptor x h x w floats each,
// channel-major) and the matches between them.
struct RegressionMaps {
  const float* query = nullptr;
  const float* templ = nullptr;
  int h = 0, w = 0;
  std::vector<PatchMatch>* matches = nullptr;
};

class GigaPoseNetworks {
 public:
  // Reads a weight file (nn/weight_file.h; the architecture comes from its metadata). Throws
  // gigapose::Error naming the file for a bad file, or for device "cuda" without CUDA.
  static std::unique_ptr<GigaPoseNetworks> Load(const std::string& weights_path, const NetworkOptions& options);
  // Random-initialised networks (DINOv2 / ISTNet init rules) from a fixed seed: for benchmarks and tests.
  static std::unique_ptr<GigaPoseNetworks> CreateRandom(const NetworkArchitecture& architecture,
                                                        const NetworkOptions& options, uint64_t seed = 0);
  ~GigaPoseNetworks();

  // Runs the tasks side by side on the inter-op workers (in order on this thread without them) and returns when
  // all are done, rethrowing the first task's exception. Network calls inside a task run on its worker's one
  // intra-op thread. A task must not call RunConcurrently.
  void RunConcurrently(const std::vector<std::function<void()>>& tasks) const;
  // The inter-op workers (NetworkOptions::inter_op on the CPU with >= 2 threads: one per thread); 0 = none.
  int inter_op_workers() const;

  // F_ae features of n crops: n x D x 16 x 16, unit L2 norm per patch.
  Features AeFeatures(const float* chw, int n) const;
  Features AeFeatures(const std::vector<cv::Mat>& images) const;
  // F_ae of n crops on a grid x grid cell grid (AeNetworkImpl::AeFeaturesOnGrid): n x D x grid x grid.
  Features AeFeaturesOnGrid(const float* chw, int n, int grid) const;
  // F_ist features of n crops: n x descriptor x 16 x 16.
  Features IstFeatures(const float* chw, int n) const;
  Features IstFeatures(const std::vector<cv::Mat>& images) const;
  // Regressor (inference path, ISTNet.inference) on F_ist features for every patch correspondence of query map
  // `query_map` and template map `template_map`: sets each match's linear relative scale and raw tanh (cos, sin)
  // (NOT normalised, reference §5.2). Throws if a map index or a patch is out of range or the feature maps do not
  // match the architecture.
  void RegressInference(const Features& query, int query_map, const Features& templates, int template_map,
                        std::vector<PatchMatch>* matches) const;
  // The same for several map pairs in one forward pass (the rows of every job stacked). Throws if a patch is
  // outside its maps.
  void RegressInferenceBatch(const std::vector<RegressionMaps>& jobs) const;

  // Writes the current weights (float32) as a weight file; returns its hash.
  std::string Save(const std::string& path, const nlohmann::json& provenance) const;

  const NetworkArchitecture& architecture() const;
  const NetworkOptions& options() const;
  bool has_ae() const { return architecture().has_ae; }
  bool has_ist() const { return architecture().has_ist; }
  int ae_dim() const { return architecture().ae.embed_dim; }
  int ist_dim() const { return architecture().ist.descriptor_size; }
  // FNV-1a hash of the weight file ("random-<seed>" for CreateRandom); ties template banks to weights.
  const std::string& weights_hash() const;
  // In-plane rotated query crops the file recommends (provenance "query_rotations", written for a model whose
  // accuracy was measured with them; PoseEstimatorOptions::query_rotations = 0 follows it); 1 without.
  int recommended_query_rotations() const;
  // The canonical crops the file recommends (PoseEstimatorOptions::canonical_inplane; provenance
  // "canonical_inplane": a count, or true = 1 and false = 0); 0 (no second pass) without.
  int recommended_canonical_inplane() const;
  // Whether the file recommends PoseEstimatorOptions::coarse_improvements (provenance "coarse_improvements");
  // false without.
  bool recommended_coarse_improvements() const;
  // The angle search the file recommends (PoseEstimatorOptions::angle_search; provenance "angle_search": the
  // number of angles); 0 (off) without.
  int recommended_angle_search() const;
  // One line, e.g. "F_ae DINOv2 ViT D=1024 depth=24 heads=16 patch=14 (304.4M params); F_ist ... ; cpu fp32".
  std::string Description() const;

 private:
  struct Impl;
  explicit GigaPoseNetworks(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace gigapose
