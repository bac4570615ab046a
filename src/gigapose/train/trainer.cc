#include "gigapose/train/trainer.h"

#include <atomic>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>
#include <tuple>

#include <ATen/autocast_mode.h>

#include "gigapose/nn/weight_file.h"
#include "gigapose/train/training_plot.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/progress_bar.h"
#include "gigapose/util/timer.h"

namespace gigapose {
using nlohmann::json;

namespace {

std::atomic<bool> g_stop_requested{false};
extern "C" void HandleTrainingSignal(int) { g_stop_requested.store(true); }

std::string StepDirName(int64_t step) {
  std::ostringstream s;
  s << "step_" << std::setw(8) << std::setfill('0') << step;
  return s.str();
}

// The features of the valid slots of a (B x 256 x 2) point layout: B x D x g x g features -> N x D.
torch::Tensor GatherPatchFeatures(const torch::Tensor& features, const torch::Tensor& points,
                                  const torch::Tensor& valid) {
  const int64_t b = features.size(0), d = features.size(1), g = features.size(3);
  const torch::Tensor b_index = torch::arange(b).unsqueeze(1).expand_as(valid).index({valid});
  const torch::Tensor flat = (points.select(2, 1) * g + points.select(2, 0)).index({valid});
  return features.reshape({b, d, -1}).permute({0, 2, 1}).index({b_index, flat}).to(torch::kFloat32);
}

}  // namespace

void InstallTrainingSignalHandlers() {
  std::signal(SIGINT, HandleTrainingSignal);
  std::signal(SIGTERM, HandleTrainingSignal);
}
bool TrainingStopRequested() { return g_stop_requested.load(); }
void ResetTrainingStopRequest() { g_stop_requested.store(false); }

std::shared_ptr<const MeshSource> MakeMeshSource(const TrainOptions& options) {
  if (options.mesh_source == "boxes") {
    std::vector<TriangleMesh> meshes;
    std::mt19937_64 rng(options.seed);
    std::uniform_real_distribution<float> u(0, 1);
    for (int i = 0; i < 8; ++i) {
      TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(20 + 100 * u(rng), 20 + 100 * u(rng), 20 + 100 * u(rng)));
      mesh.colors.resize(mesh.vertices.size());
      for (auto& c : mesh.colors) c = Eigen::Vector3f(u(rng), u(rng), u(rng));
      NormalizeMesh(&mesh, options.corpus.diameter_mm);
      meshes.push_back(std::move(mesh));
    }
    return std::make_shared<InMemoryMeshSource>(std::move(meshes));
  }
  const MeshCorpusReport corpus = BuildMeshCorpus(options.corpus);
  GP_LOG(INFO) << corpus.BriefReport();
  CorpusSplit split = SplitCorpus(corpus.meshes, options.corpus_holdout);
  if (options.corpus_holdout > 0) {
    GP_LOG(INFO) << "training on " << split.train.size() << " corpus meshes, " << split.holdout.size() << " held out";
  }
  return std::make_shared<CorpusMeshSource>(std::move(split.train), options.mesh_cache_capacity);
}

CorpusSplit SplitCorpus(const std::vector<CorpusEntry>& entries, int holdout) {
  GP_CHECK(holdout >= 0 && holdout < static_cast<int>(entries.size()))
      << "corpus_holdout " << holdout << " must leave training meshes (the corpus has " << entries.size() << ")";
  std::vector<int> order(entries.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::mt19937_64 rng(2024);
  for (size_t i = order.size(); i > 1; --i) {  // Fisher-Yates with an explicit draw (portable across libstdc++)
    std::swap(order[i - 1], order[rng() % i]);
  }
  CorpusSplit split;
  const size_t num_train = entries.size() - static_cast<size_t>(holdout);
  for (size_t i = 0; i < order.size(); ++i) (i < num_train ? split.train : split.holdout).push_back(entries[order[i]]);
  return split;
}

std::vector<TriangleMesh> LoadHoldoutMeshes(const TrainOptions& options, int max_meshes) {
  GP_CHECK(options.mesh_source == "corpus" && options.corpus_holdout > 0)
      << "held-out meshes need mesh_source \"corpus\" and corpus_holdout > 0";
  const CorpusSplit split = SplitCorpus(BuildMeshCorpus(options.corpus).meshes, options.corpus_holdout);
  std::vector<TriangleMesh> meshes;
  for (const CorpusEntry& entry : split.holdout) {
    if (static_cast<int>(meshes.size()) >= max_meshes) break;
    meshes.push_back(LoadCorpusMesh(entry.dir));
  }
  return meshes;
}

Trainer::Trainer(const TrainOptions& options, const std::string& run_dir, bool resume)
    : options_(options), run_dir_(run_dir) {
  options_.Check();
  architecture_ = options_.Architecture();
  const int threads = options_.num_threads > 0 ? options_.num_threads
                                               : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  at::set_num_threads(threads);
  torch::manual_seed(options_.seed);
  if (architecture_.has_ae) {
    ae_ = MakeAeNetwork(architecture_.ae);
    ae_->InitRandom();
  }
  if (architecture_.has_ist) {
    ist_ = IstNet(architecture_.ist);
    ist_->InitRandom();
  }
  if (!options_.init_weights.empty()) {
    const WeightFile init = ReadWeightFile(options_.init_weights);
    std::map<std::string, torch::Tensor> tensors = init.tensors;
    init_provenance_ = {{"file", options_.init_weights}, {"hash", init.hash}, {"provenance", init.provenance}};
    // Tensors under a keep_random prefix are replaced by this run's random init before loading.
    std::map<std::string, torch::Tensor> random;
    if (ae_) random.merge(ModuleTensors(*ae_, "ae."));
    if (ist_) random.merge(ModuleTensors(*ist_, "ist."));
    for (const std::string& prefix : options_.init_weights_keep_random) {
      int kept = 0;
      for (const auto& [name, tensor] : random) {
        if (name.rfind(prefix, 0) != 0) continue;
        tensors[name] = tensor;
        ++kept;
      }
      GP_CHECK(kept > 0) << "init_weights_keep_random: no tensor of the networks starts with '" << prefix << "'";
      GP_LOG(INFO) << "init_weights: " << kept << " tensors under '" << prefix << "' keep their random init";
    }
    std::set<std::string> consumed;
    for (auto [module, prefix, held] : {std::make_tuple(static_cast<torch::nn::Module*>(ae_.get()), "ae.",
                                                        init.architecture.has_ae),
                                        std::make_tuple(static_cast<torch::nn::Module*>(ist_.get()), "ist.",
                                                        init.architecture.has_ist)}) {
      if (!module) continue;
      if (held) {
        LoadModuleTensors(*module, tensors, prefix, options_.init_weights, &consumed);
      } else {
        GP_LOG(INFO) << "init_weights: '" << options_.init_weights << "' holds no " << prefix
                     << "* network; it keeps its random init";
      }
    }
  }
  if (ae_ && !options_.ae_train_prefixes.empty()) {
    int trained = 0;
    for (auto& item : ae_->named_parameters(true)) {
      bool on = false;
      for (const std::string& prefix : options_.ae_train_prefixes) on = on || item.key().rfind(prefix, 0) == 0;
      item.value().set_requires_grad(on);
      trained += on;
    }
    GP_CHECK(trained > 0) << "train option ae_train_prefixes selects no F_ae parameter";
  }
  using torch::optim::AdamW;
  using torch::optim::AdamWOptions;
  if (ae_ && options_.train_ae) {
    std::vector<torch::Tensor> params;
    for (const torch::Tensor& p : ae_->parameters()) {
      if (p.requires_grad()) params.push_back(p);
    }
    optim_ae_ = std::make_unique<AdamW>(params, AdamWOptions(options_.lr_ae).weight_decay(options_.weight_decay));
  }
  if (ist_ && options_.train_ist) {
    optim_ist_ =
        std::make_unique<AdamW>(ist_->parameters(), AdamWOptions(options_.lr_ist).weight_decay(options_.weight_decay));
  }
  if (ae_) ae_->train(options_.train_ae);
  if (ist_) ist_->train(options_.train_ist);

  const std::string latest = JoinPaths(run_dir_, "checkpoints/latest");
  const std::string options_path = JoinPaths(run_dir_, "options.json");
  if (resume) {
    GP_CHECK(FileExists(latest)) << "--resume: '" << run_dir_ << "' has no checkpoint (" << latest << ")";
    // Through TrainOptions and back, so that a field added since the run started compares as its default.
    json saved = ToJson(TrainOptionsFromJson(ReadJsonFile(options_path))), now = ToJson(options_);
    // What may change on resume: the length, how the work is spread over the machine (threads, data workers,
    // queue depth, progress bar) and how often validation runs. None changes the data stream or the update rule;
    // another thread count can change float rounding, so only a resume with the same threads is bit-exact.
    for (json* j : {&saved, &now}) {
      for (const char* key : {"steps", "num_threads", "queue", "progress_bar"}) j->erase(key);
      if (j->contains("validation")) (*j)["validation"].erase("every");  // how often, not what, is validated
    }
    GP_CHECK(saved == now) << "--resume: the options differ from the run's " << options_path
                           << " (only steps, num_threads, queue, progress_bar and validation.every may change)";
    std::string name = ReadTextFile(latest);
    while (!name.empty() && (name.back() == '\n' || name.back() == ' ')) name.pop_back();
    LoadCheckpoint(JoinPaths(JoinPaths(run_dir_, "checkpoints"), name));
    GP_LOG(INFO) << "resumed " << run_dir_ << " at step " << step_;
  } else {
    GP_CHECK(!FileExists(options_path))
        << "'" << run_dir_ << "' already holds a run (options.json); use --resume or another --out";
    CreateDirs(JoinPaths(run_dir_, "checkpoints"));
    WriteJsonFile(options_path, ToJson(options_));
  }
}

Trainer::~Trainer() = default;

torch::Tensor Trainer::FlatParameters() const {
  std::vector<torch::Tensor> parts;
  if (ae_) for (const auto& p : ae_->parameters()) parts.push_back(p.detach().reshape(-1));
  if (ist_) for (const auto& p : ist_->parameters()) parts.push_back(p.detach().reshape(-1));
  return torch::cat(parts);
}

void Trainer::SetLearningRates() {
  const double f = options_.lr_warmup_steps > 0
                       ? std::min(1.0, static_cast<double>(step_ + 1) / static_cast<double>(options_.lr_warmup_steps))
                       : 1.0;
  auto set = [f](torch::optim::AdamW* optim, double base) {
    if (optim == nullptr) return;
    for (auto& group : optim->param_groups()) static_cast<torch::optim::AdamWOptions&>(group.options()).lr(base * f);
  };
  set(optim_ae_.get(), options_.lr_ae);
  set(optim_ist_.get(), options_.lr_ist);
}

Trainer::HardestOtherViews Trainer::PickHardestOtherViews(const torch::Tensor& query_features,
                                                          const TrainingBatch& batch) {
  const int64_t b = batch.other_view_cells.size(0), m = batch.other_view_cells.size(1);
  const int64_t a = batch.other_view_cells.size(2), cells = batch.other_view_cells.size(3);
  const int grid = options_.loss.angle_rank_grid;
  torch::Tensor best;  // B x M: the angle index of each view's highest score
  {
    torch::NoGradGuard no_grad;
    const torch::Tensor f = ae_->AeFeaturesOnGrid(batch.other_view_images, grid);
    const torch::Tensor scores = AngleSearchScores(query_features, batch.query_cells,
                                                   f.reshape({b, m * a, f.size(1), grid, grid}),
                                                   batch.other_view_cells.reshape({b, m * a, cells}));
    best = scores.reshape({b, m, a}).argmax(2);
  }
  const torch::Tensor rows = torch::arange(b * m, torch::kInt64) * a + best.reshape({-1});  // into B*M*A
  HardestOtherViews out;
  out.images = batch.other_view_images.index_select(0, rows);
  out.cells = batch.other_view_cells.reshape({b * m * a, cells}).index_select(0, rows).reshape({b, m, cells});
  return out;
}

StepStats Trainer::Forward(const TrainingBatch& batch, bool backward) {
  StepStats stats;
  stats.step = step_;
  const int64_t b = batch.query_images.size(0);
  const torch::Tensor valid = (batch.template_points >= 0).all(-1).logical_and((batch.query_points >= 0).all(-1));
  stats.num_pairs = valid.sum().item<int64_t>();
  GP_CHECK(stats.num_pairs > 0) << "training batch has no valid correspondence";
  const bool autocast = options_.bf16;
  if (autocast) {
    at::autocast::set_cpu_enabled(true);
    at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
  }
  torch::Tensor total = torch::zeros({}, torch::kFloat32);
  try {
    if (options_.train_ae) {
      const torch::Tensor f_t = ae_->AeFeatures(batch.template_images);  // B x D x 16 x 16, normalised
      const torch::Tensor f_q = ae_->AeFeatures(batch.query_images);
      const torch::Tensor infonce = InfoNceLoss(GatherPatchFeatures(f_t, batch.template_points, valid),
                                                GatherPatchFeatures(f_q, batch.query_points, valid),
                                                options_.loss.tau);
      stats.infonce = infonce.item<double>();
      total = total + infonce;
      if (options_.loss.rotation_weight > 0) {
        GP_CHECK(batch.rotated_images.defined())
            << "loss.rotation_weight > 0 needs the batch's rotated templates (CollateBatch(pairs, true))";
        const torch::Tensor f_r = ae_->AeFeatures(batch.rotated_images);
        const torch::Tensor rotated_valid = (batch.rotated_points >= 0).all(-1);
        if (rotated_valid.any().item<bool>()) {
          const torch::Tensor rotation =
              InfoNceLoss(GatherPatchFeatures(f_t, batch.rotated_source_points, rotated_valid),
                          GatherPatchFeatures(f_r, batch.rotated_points, rotated_valid), options_.loss.tau);
          stats.rotation_infonce = rotation.item<double>();
          total = total + options_.loss.rotation_weight * rotation;
        }
      }
      if (options_.loss.angle_rank_weight > 0) {
        GP_CHECK(batch.angle_copy_images.defined())
            << "loss.angle_rank_weight > 0 needs the batch's angle copies (CollateBatch's AngleCopies)";
        const int grid = options_.loss.angle_rank_grid;
        const int64_t k = batch.angle_copy_cells.size(1);
        const torch::Tensor f_q = ae_->AeFeaturesOnGrid(batch.query_images, grid);
        const torch::Tensor f_c = ae_->AeFeaturesOnGrid(batch.angle_copy_images, grid);
        torch::Tensor copies = f_c.reshape({b, k, f_c.size(1), grid, grid});
        torch::Tensor copy_cells = batch.angle_copy_cells;
        if (batch.other_view_images.defined()) {
          const HardestOtherViews hardest = PickHardestOtherViews(f_q.detach(), batch);
          const torch::Tensor f_o = ae_->AeFeaturesOnGrid(hardest.images, grid);
          copies = torch::cat({copies, f_o.reshape({b, -1, f_o.size(1), grid, grid})}, 1);
          copy_cells = torch::cat({copy_cells, hardest.cells}, 1);
        }
        const AngleRankResult rank =
            AngleRankLoss(f_q, batch.query_cells, copies, copy_cells, options_.loss.angle_rank_tau);
        stats.angle_rank = rank.loss.item<double>();
        stats.angle_rank_accuracy = rank.accuracy;
        total = total + options_.loss.angle_rank_weight * rank.loss;
      }
    }
    if (options_.train_ist) {
      const IstForwardOutput out =
          ist_->Forward(batch.template_images, batch.query_images, batch.template_points, batch.query_points);
      const torch::Tensor gt_scale = batch.gt_scale.unsqueeze(1).expand({b, valid.size(1)}).index({valid});
      const torch::Tensor gt_cs = CosSin(batch.gt_inplane.unsqueeze(1).expand({b, valid.size(1)}).index({valid}));
      const torch::Tensor pred_scale = out.scale.reshape({-1}).to(torch::kFloat32);
      const torch::Tensor pred_cs = out.cos_sin.to(torch::kFloat32);
      const RegressionLosses r = ComputeRegressionLosses(pred_scale, pred_cs, gt_scale, gt_cs, step_, options_.loss);
      stats.scale = r.scale.item<double>();
      stats.inplane = r.inplane.item<double>();
      stats.inplane_error_deg = InplaneGeodesicDistance(pred_cs.detach(), gt_cs).item<double>() * 180.0 / M_PI;
      const torch::Tensor raw_cs = out.cos_sin_raw.to(torch::kFloat32);
      stats.inplane_norm = raw_cs.detach().norm(2, 1).mean().item<double>();
      total = total + r.scale + r.inplane;
      if (options_.loss.inplane_norm_weight > 0) {
        total = total + options_.loss.inplane_norm_weight * InplaneNormPenalty(raw_cs);
      }
    }
  } catch (...) {
    if (autocast) at::autocast::set_cpu_enabled(false);
    throw;
  }
  if (autocast) {
    at::autocast::set_cpu_enabled(false);
    at::autocast::clear_cache();
  }
  stats.loss = total.item<double>();
  GP_CHECK(std::isfinite(stats.loss)) << "training loss is not finite at step " << step_ << " (infonce "
                                      << stats.infonce << ", scale " << stats.scale << ", inplane " << stats.inplane
                                      << ")";
  if (backward) {
    if (optim_ae_) optim_ae_->zero_grad();
    if (optim_ist_) optim_ist_->zero_grad();
    total.backward();
    if (options_.grad_clip_norm > 0) {
      if (optim_ae_) torch::nn::utils::clip_grad_norm_(ae_->parameters(), options_.grad_clip_norm);
      if (optim_ist_) torch::nn::utils::clip_grad_norm_(ist_->parameters(), options_.grad_clip_norm);
    }
  }
  return stats;
}

StepStats Trainer::Step(const TrainingBatch& batch) {
  SetLearningRates();
  StepStats stats = Forward(batch, /*backward=*/true);
  if (optim_ae_) {
    optim_ae_->step();
    ae_->ClearCache();  // the cached positional table was computed from the old pos_embed
    stats.lr_ae = static_cast<torch::optim::AdamWOptions&>(optim_ae_->param_groups()[0].options()).lr();
  }
  if (optim_ist_) {
    optim_ist_->step();
    stats.lr_ist = static_cast<torch::optim::AdamWOptions&>(optim_ist_->param_groups()[0].options()).lr();
  }
  ++step_;
  return stats;
}

StepStats Trainer::Evaluate(const TrainingBatch& batch) {
  torch::NoGradGuard no_grad;
  return Forward(batch, /*backward=*/false);
}

std::string DataStreamKey(const TrainOptions& options) {
  const json full = ToJson(options);
  json stream;
  for (const char* key : {"mesh_source", "corpus", "corpus_holdout", "sampler", "seed"}) stream[key] = full[key];
  if (options.corpus.kicad_dir.empty()) {  // furniture only: the key of the streams made before KiCad existed
    stream["corpus"].erase("kicad_dir");
    stream["corpus"].erase("kicad_per_family");
  }
  if (options.sampler.other_views == 0) {  // the key of the streams made before other views existed
    stream["sampler"].erase("other_views");
    stream["sampler"].erase("other_view_min_deg");
  }
  return "stream_" + HashBytes(stream.dump().data(), stream.dump().size());
}

int64_t FillPairCache(const TrainOptions& options, int64_t count, bool progress) {
  options.Check();
  GP_CHECK(!options.queue.cache_dir.empty()) << "FillPairCache: the options have no queue.cache_dir";
  PairQueueOptions queue = options.queue;
  queue.cache_dir = JoinPaths(queue.cache_dir, DataStreamKey(options));
  PairQueue pairs(MakeMeshSource(options), options.sampler, queue, options.seed, 0);
  ProgressBar bar("filling the pair cache " + queue.cache_dir, static_cast<int>(count), progress);
  for (int64_t i = 0; i < count; ++i) {
    pairs.Next();
    bar.Tick();
  }
  bar.Finish();
  return count - static_cast<int64_t>(pairs.cache_hits());
}

TrainingBatch Trainer::NextBatch() {
  if (!queue_) {
    if (!meshes_) meshes_ = MakeMeshSource(options_);
    PairQueueOptions queue = options_.queue;
    if (!queue.cache_dir.empty()) queue.cache_dir = JoinPaths(queue.cache_dir, DataStreamKey(options_));
    queue_ = std::make_unique<PairQueue>(meshes_, options_.sampler, queue, options_.seed, next_sample_);
  }
  std::vector<TrainingPair> pairs;
  for (int i = 0; i < options_.batch_size; ++i) pairs.push_back(queue_->Next());
  next_sample_ += options_.batch_size;
  AngleCopies copies;
  if (options_.train_ae && options_.loss.angle_rank_weight > 0) {
    copies.count = options_.loss.angle_rank_copies;
    copies.step_deg = options_.loss.angle_rank_step_deg;
    copies.grid = options_.loss.angle_rank_grid;
    copies.other_views = options_.sampler.other_views > 0;
    copies.other_view_angles = options_.loss.angle_rank_other_view_angles;
  }
  return CollateBatch(pairs, options_.train_ae && options_.loss.rotation_weight > 0, copies);
}

void Trainer::SaveCheckpoint() {
  const std::string name = StepDirName(step_);
  const std::string dir = JoinPaths(JoinPaths(run_dir_, "checkpoints"), name);
  CreateDirs(dir);
  if (ae_) {
    torch::serialize::OutputArchive archive;
    ae_->save(archive);
    archive.save_to(JoinPaths(dir, "ae.pt"));
  }
  if (ist_) {
    torch::serialize::OutputArchive archive;
    ist_->save(archive);
    archive.save_to(JoinPaths(dir, "ist.pt"));
  }
  if (optim_ae_) torch::save(*optim_ae_, JoinPaths(dir, "optim_ae.pt"));
  if (optim_ist_) torch::save(*optim_ist_, JoinPaths(dir, "optim_ist.pt"));
  torch::save(at::detail::getDefaultCPUGenerator().get_state(), JoinPaths(dir, "torch_rng.pt"));
  WriteJsonFile(JoinPaths(dir, "state.json"), {{"step", step_}, {"next_sample", next_sample_}, {"seed", options_.seed}});
  WriteTextFile(JoinPaths(run_dir_, "checkpoints/latest"), name + "\n");
}

void Trainer::LoadCheckpoint(const std::string& dir) {
  const json state = ReadJsonFile(JoinPaths(dir, "state.json"));
  step_ = state.at("step").get<int64_t>();
  next_sample_ = state.at("next_sample").get<uint64_t>();
  if (ae_) {
    torch::serialize::InputArchive archive;
    archive.load_from(JoinPaths(dir, "ae.pt"));
    ae_->load(archive);
    ae_->ClearCache();
  }
  if (ist_) {
    torch::serialize::InputArchive archive;
    archive.load_from(JoinPaths(dir, "ist.pt"));
    ist_->load(archive);
  }
  if (optim_ae_) torch::load(*optim_ae_, JoinPaths(dir, "optim_ae.pt"));
  if (optim_ist_) torch::load(*optim_ist_, JoinPaths(dir, "optim_ist.pt"));
  torch::Tensor rng_state;
  torch::load(rng_state, JoinPaths(dir, "torch_rng.pt"));
  at::Generator generator = at::detail::getDefaultCPUGenerator();
  generator.set_state(rng_state);
}

void Trainer::SaveWeights(const std::string& path, const WeightRecommendations& recommendations) {
  const std::string& inference_dtype = recommendations.inference_dtype;
  WeightFile weights;
  weights.architecture = architecture_;
  weights.provenance = {{"trainer", "gigapose train"}, {"step", step_}, {"options", ToJson(options_)}};
  if (!inference_dtype.empty()) weights.provenance["inference_dtype"] = inference_dtype;
  if (recommendations.query_rotations > 0) weights.provenance["query_rotations"] = recommendations.query_rotations;
  if (!init_provenance_.is_null()) weights.provenance["init_weights"] = init_provenance_;
  if (ae_) for (auto& item : ModuleTensors(*ae_, "ae.")) weights.tensors.insert(item);
  if (ist_) for (auto& item : ModuleTensors(*ist_, "ist.")) weights.tensors.insert(item);
  WriteWeightFile(path, weights);
}

ValidationReport Trainer::RunValidation() {
  GP_CHECK(options_.validation.enabled()) << "validation is off (validation.models_dir is empty)";
  GP_CHECK(ae_ && ist_) << "validation needs both F_ae and F_ist";
  if (validation_meshes_.empty()) {
    validation_meshes_ = options_.validation.source == "corpus_holdout"
                             ? LoadHoldoutMeshes(options_, options_.validation.max_objects)
                             : LoadValidationMeshes(options_.validation);
  }
  const ValidationReport r = Validate(*ae_, ist_, validation_meshes_, options_.sampler, options_.validation);
  const std::string path = JoinPaths(run_dir_, "val.csv");
  const bool fresh = !FileExists(path);
  std::ofstream csv(path, std::ios::app);
  GP_CHECK(csv.good()) << "cannot write '" << path << "'";
  if (fresh) csv << "step,num_queries,acc_20deg,acc_40deg,median_viewpoint_error_deg,median_inplane_error_deg,median_scale_error\n";
  csv << step_ << "," << r.num_queries << "," << r.accuracy_20deg << "," << r.accuracy_40deg << ","
      << r.median_viewpoint_error_deg << "," << r.median_inplane_error_deg << "," << r.median_scale_error << "\n";
  csv.close();
  GP_LOG(INFO) << "step " << step_ << ": " << r.BriefReport();
  WriteTrainingPlot(run_dir_);
  return r;
}

int64_t Trainer::Run() {
  const int64_t start = step_;
  const std::string csv_path = JoinPaths(run_dir_, "log.csv");
  const bool new_csv = !FileExists(csv_path);
  std::ofstream csv(csv_path, std::ios::app);
  GP_CHECK(csv.good()) << "cannot write '" << csv_path << "'";
  const std::string header =
      "step,loss,infonce,scale,inplane,inplane_error_deg,num_pairs,lr_ae,lr_ist,samples_per_s,seconds,inplane_norm,"
      "rotation_infonce,angle_rank,angle_rank_accuracy";
  if (!new_csv) {
    std::ifstream in(csv_path);
    std::string first;
    std::getline(in, first);
    GP_CHECK(first == header) << "'" << csv_path << "' was written by another version (columns " << first
                              << "); resume it with that version, or start a new run from its weights "
                              << "(train --export-weights, then init_weights)";
  }
  if (new_csv) csv << header << "\n";
  const int64_t todo = std::max<int64_t>(0, options_.steps - step_);
  ProgressBar bar("training", static_cast<int>(todo), options_.progress_bar);
  Timer timer;
  while (step_ < options_.steps) {
    if (TrainingStopRequested()) {
      GP_LOG(WARNING) << "stop requested at step " << step_ << ": writing a checkpoint";
      break;
    }
    const TrainingBatch batch = NextBatch();
    const StepStats s = Step(batch);
    const double elapsed = timer.ElapsedSeconds();
    const double rate = elapsed > 0 ? (step_ - start) * options_.batch_size / elapsed : 0.0;
    if (step_ % options_.log_every == 0 || step_ == options_.steps) {
      csv << step_ << "," << s.loss << "," << s.infonce << "," << s.scale << "," << s.inplane << ","
          << s.inplane_error_deg << "," << s.num_pairs << "," << s.lr_ae << "," << s.lr_ist << "," << rate << ","
          << elapsed << "," << s.inplane_norm << "," << s.rotation_infonce << "," << s.angle_rank << ","
          << s.angle_rank_accuracy << "\n";
      csv.flush();
    }
    std::ostringstream suffix;
    suffix << std::setprecision(4) << "loss " << s.loss << " (nce " << s.infonce << ", rotation " << s.rotation_infonce
           << ", angle rank " << s.angle_rank << ", scale " << s.scale << ", inplane " << s.inplane << ") "
           << std::setprecision(3) << rate << " pairs/s";
    bar.Tick(1, suffix.str());
    if (step_ % options_.checkpoint_every == 0) SaveCheckpoint();
    if (options_.validation.enabled() && options_.validation.every > 0 &&
        step_ % options_.validation.every == 0 && step_ < options_.steps) {
      RunValidation();
    }
  }
  bar.Finish();
  SaveCheckpoint();
  if (step_ >= options_.steps) {
    SaveWeights(JoinPaths(run_dir_, "weights.gpw"));
    if (options_.validation.enabled() && step_ > start) RunValidation();
  }
  csv.close();
  if (step_ > start) WriteTrainingPlot(run_dir_);
  if (queue_) {
    GP_LOG(INFO) << "data generation: " << queue_->SamplesPerSecond() << " pairs/s (" << queue_->cache_hits()
                 << " read from the pair cache)";
  }
  return step_ - start;
}

}  // namespace gigapose
