#pragma once

// GigaPose training loop (docs/REFERENCE.md §9.5-§9.6; LibTorch header, train layer).
//
//   TrainOptions options = ReadTrainOptions("configs/train_tiny.json");   // checked before any work
//   Trainer trainer(options, "run/");          // builds the networks, optimisers and the data queue
//   trainer.Run();                              // steps until options.steps, checkpoints, CSV log
//
// Per step: a batch of `batch_size` pairs (pair_sampler.h) -> F_ae on template and query crops, InfoNCE over
// every valid GT patch pair of the batch (template features first); F_ist forward (ISTNet.forward: both
// backbones, gather [query, template] features, regress, normalise) -> scale and in-plane losses with the
// warm-up rule (losses.h). Total = InfoNCE + scale + in-plane. Two AdamW optimisers (F_ae lr 1e-5, F_ist
// lr 1e-4, weight decay 5e-4) with a linear lr warm-up over 200 steps (lr = base * min(1, (step + 1) / 200)),
// then constant; optional gradient-norm clipping and bf16 autocast.
//
// Run directory: options.json (the options used), log.csv (one line per logged step), checkpoints/
// step_<N>/{model.pt, optim_ae.pt, optim_ist.pt, state.json} and checkpoints/latest (the name of the last
// complete one), final weights.gpw (nn/weight_file.h). A checkpoint is written every checkpoint_every steps
// and when SIGINT/SIGTERM arrives (then Run() returns early). Resume (Trainer(options, dir, true)) restores
// model, optimiser moments, step, the torch RNG and the data-stream position, so it continues exactly.
// The data stream is deterministic per (seed, sample index) (pair_sampler.h). With validation.models_dir set,
// validation.h runs every validation.every steps and at the end (val.csv).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "gigapose/nn/ae_network.h"
#include "gigapose/nn/ist_net.h"
#include "gigapose/nn/network_architecture.h"
#include "gigapose/train/losses.h"
#include "gigapose/train/pair_sampler.h"
#include "gigapose/train/training_batch.h"
#include "gigapose/train/training_data.h"
#include "gigapose/train/validation.h"

namespace gigapose {

struct TrainOptions {
  // Networks.
  std::string ae_preset = "vit_s";     // AeNetArchitecture::Preset name (official: vit_l); "architecture" overrides
  nlohmann::json architecture;         // optional NetworkArchitecture JSON (network_architecture.h)
  std::string init_weights;            // optional weight file to start from (else random init); a network the
                                       // file does not hold (e.g. F_ist of an F_ae-only file) keeps its random init
  std::vector<std::string> init_weights_keep_random;  // tensor-name prefixes ("ist.regressor.inplane_predictor.")
                                                      // that keep their random init instead (restart a head)
  bool train_ae = true;                // InfoNCE term (reference trains both)
  // F_ae parameters that are trained (name prefixes without "ae.", e.g. {"proj."} = trunk frozen, or
  // {"trunk.block_11_", "trunk.block_12_", "proj."} = fine-tuned from block 11); empty = all (the reference).
  // The others keep their initial values (no gradient is computed for them).
  std::vector<std::string> ae_train_prefixes;
  bool train_ist = true;               // scale + in-plane terms
  // Optimisation (§9.6).
  int batch_size = 12;                 // machine.batch_size: 12 pairs per GPU per step
  int64_t steps = 10000;               // the released checkpoint is at 10k iterations
  double lr_ae = 1e-5;                 // AdamW lr of F_ae (DINOv2)
  double lr_ist = 1e-4;                // AdamW lr of F_ist
  double weight_decay = 5e-4;          // both optimisers
  int64_t lr_warmup_steps = 200;       // linear lr warm-up
  double grad_clip_norm = 0.0;         // max total gradient norm per network (0 = off; the reference has none)
  bool bf16 = false;                   // CPU autocast to bfloat16 for the forward pass
  uint64_t seed = 0;                   // torch init + data stream
  int num_threads = 0;                 // torch intra-op threads (0 = hardware concurrency)
  // Bookkeeping.
  int64_t checkpoint_every = 1000;     // the reference checkpoints every 1000 steps
  int64_t log_every = 10;              // CSV/progress line every N steps
  bool progress_bar = true;
  // Data.
  std::string mesh_source = "corpus";  // "corpus" (Sweet Home 3D, training_data.h) or "boxes" (procedural, tests)
  MeshCorpusOptions corpus;            // cache_dir, diameter_mm, max_meshes, ...
  int corpus_holdout = 0;              // corpus meshes never trained on (SplitCorpus); validation source
                                       // "corpus_holdout" renders its queries from them
  int mesh_cache_capacity = 128;       // corpus meshes kept loaded in memory (LRU); >= corpus size = no reloads
  PairSamplerOptions sampler;          // rendering and augmentation of pairs
  PairQueueOptions queue;              // background generator threads
  LossOptions loss;                    // tau, clamps, the 200-step MSE warm-up
  ValidationOptions validation;        // held-out YCB-V objects (models_dir empty = off)

  void Check() const;  // throws naming the field for impossible values
  NetworkArchitecture Architecture() const;
};

// JSON I/O. FromJson throws naming the key for an unknown key (at any level), a wrong type or an impossible
// value; missing keys keep their defaults.
nlohmann::json ToJson(const TrainOptions& options);
TrainOptions TrainOptionsFromJson(const nlohmann::json& json);
TrainOptions ReadTrainOptions(const std::string& path);

struct StepStats {
  int64_t step = 0;
  double loss = 0, infonce = 0, scale = 0, inplane = 0;
  double rotation_infonce = 0;   // LossOptions::rotation_weight's InfoNCE (unweighted); 0 when off
  double angle_rank = 0;         // LossOptions::angle_rank_weight's AngleRankLoss (unweighted); 0 when off
  double angle_rank_accuracy = 0;  // fraction of the pairs whose GT-angle copy scores highest (AngleRankLoss)
  double inplane_error_deg = 0;  // geodesic_distance metric of the batch, degrees
  double inplane_norm = 0;       // mean length of the raw tanh (cos, sin): sqrt(2) = both units saturated
  int64_t num_pairs = 0;         // valid correspondences
  double lr_ae = 0, lr_ist = 0;
};

// What a weight file recommends to the commands that run it (measured with the model):
struct WeightRecommendations {
  std::string inference_dtype;  // "bf16" / "fp32" (NetworkOptions::force_fp32 overrides); empty = none
  int query_rotations = 0;      // PoseEstimatorOptions::query_rotations = 0 follows it; 0 = none (1 crop)
};

class Trainer {
 public:
  // Creates (or, with resume, reopens) the run directory. Throws if it holds a run and resume is false, or
  // resume is true and it holds no checkpoint, or the saved options differ in anything but `steps`.
  Trainer(const TrainOptions& options, const std::string& run_dir, bool resume = false);
  ~Trainer();

  // Steps until options.steps (or a signal); returns the number of steps done in this call.
  int64_t Run();
  // One optimisation step on a given batch (no data queue involved); increments step().
  StepStats Step(const TrainingBatch& batch);
  // Loss on a batch without updating anything (eval mode off: same BN mode as training).
  StepStats Evaluate(const TrainingBatch& batch);
  void SaveCheckpoint();
  // The recommendations are stored in the file's provenance (what the model was measured with).
  void SaveWeights(const std::string& path, const WeightRecommendations& recommendations = {});
  // Validation on options.validation (appends to <run>/val.csv); throws if models_dir is empty.
  ValidationReport RunValidation();

  int64_t step() const { return step_; }
  AeNetworkImpl& ae() { return *ae_; }
  IstNet& ist() { return ist_; }
  // All parameters of both networks flattened in one tensor (tests).
  torch::Tensor FlatParameters() const;

 private:
  StepStats Forward(const TrainingBatch& batch, bool backward);
  // The angle-ranking loss's other-view negatives (AngleCopies::other_views): of each view's candidates
  // (TrainingBatch::other_view_*), the one that F_ae, without gradients, scores highest against the query, as the
  // angle search would meet it. query_features: B x D x g x g.
  struct HardestOtherViews {
    torch::Tensor images;  // B*M x 3 x 224 x 224, pair-major
    torch::Tensor cells;   // B x M x g*g bool
  };
  HardestOtherViews PickHardestOtherViews(const torch::Tensor& query_features, const TrainingBatch& batch);
  void SetLearningRates();
  void LoadCheckpoint(const std::string& dir);
  TrainingBatch NextBatch();

  TrainOptions options_;
  std::string run_dir_;
  NetworkArchitecture architecture_;
  std::shared_ptr<AeNetworkImpl> ae_;  // DINOv2 ViT or ResNet
  IstNet ist_{nullptr};
  std::unique_ptr<torch::optim::AdamW> optim_ae_, optim_ist_;
  std::shared_ptr<const MeshSource> meshes_;
  std::unique_ptr<PairQueue> queue_;
  std::vector<TriangleMesh> validation_meshes_;
  int64_t step_ = 0;
  uint64_t next_sample_ = 0;
  nlohmann::json init_provenance_;  // file, hash and provenance of options.init_weights (null: none)
};

// Splits the corpus into training meshes and `holdout` held-out meshes: a fixed shuffle (seed 2024, the
// same for every run and training seed) of the corpus order, the last `holdout` entries held out.
// Throws if holdout leaves no training mesh.
struct CorpusSplit {
  std::vector<CorpusEntry> train, holdout;
};
CorpusSplit SplitCorpus(const std::vector<CorpusEntry>& entries, int holdout);

// The name of the pair-cache folder of the options' data stream (queue.cache_dir/<key>): a hash of everything
// that determines the pairs (mesh source, corpus, hold-out, sampler options, seed), so candidates trained on the
// same stream share it and any other stream gets its own.
std::string DataStreamKey(const TrainOptions& options);

// Renders pairs [0, count) of the options' data stream into the pair cache (queue.cache_dir/DataStreamKey),
// with queue.num_workers threads, without training; pairs already there are kept. Returns the pairs rendered.
// Candidates trained on the stream afterwards read them instead of rendering.
int64_t FillPairCache(const TrainOptions& options, int64_t count, bool progress = true);

// Builds the mesh source named by options.mesh_source (for "corpus": the training part of SplitCorpus).
std::shared_ptr<const MeshSource> MakeMeshSource(const TrainOptions& options);
// The held-out corpus meshes (options.corpus_holdout of them), loaded, at most `max_meshes`.
std::vector<TriangleMesh> LoadHoldoutMeshes(const TrainOptions& options, int max_meshes);

// Installs SIGINT/SIGTERM handlers that make Trainer::Run checkpoint and return; returns whether one arrived.
void InstallTrainingSignalHandlers();
bool TrainingStopRequested();
void ResetTrainingStopRequest();

}  // namespace gigapose
