// The TrainOptions half of trainer.h: checks, the architecture they describe, and the JSON binding of a training
// config (every key known, unknown keys rejected), through the option registry (util/option_registry.h).
#include "gigapose/train/trainer.h"

#include <string>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/option_registry.h"

namespace gigapose {
using nlohmann::json;

namespace {

// The binding of every TrainOptions field that a config file holds, each named once: the dotted name is its
// JSON path (configs/train*.json, a run's options.json). The help texts are empty: these options come from
// config files, and each field is documented where it is declared (trainer.h and the option structs it holds).
void RegisterCorpusOptions(MeshCorpusOptions* c, OptionRegistry* r) {
  r->Add("corpus.furniture_dir", &c->furniture_dir, "");
  r->Add("corpus.cache_dir", &c->cache_dir, "");
  r->Add("corpus.excluded_categories", &c->excluded_categories, "");
  r->Add("corpus.diameter_mm", &c->diameter_mm, "");
  r->Add("corpus.max_texture_size", &c->max_texture_size, "");
  r->Add("corpus.min_vertices", &c->min_vertices, "");
  r->Add("corpus.max_meshes", &c->max_meshes, "");
  r->Add("corpus.kicad_dir", &c->kicad_dir, "");
  r->Add("corpus.kicad_per_family", &c->kicad_per_family, "");
}

void RegisterSamplerOptions(PairSamplerOptions* s, OptionRegistry* r) {
  r->Add("sampler.width", &s->width, "");
  r->Add("sampler.height", &s->height, "");
  r->Add("sampler.fx_min", &s->fx_min, "");
  r->Add("sampler.fx_max", &s->fx_max, "");
  r->Add("sampler.principal_jitter_px", &s->principal_jitter_px, "");
  r->Add("sampler.object_size_min_px", &s->object_size_min_px, "");
  r->Add("sampler.object_size_max_px", &s->object_size_max_px, "");
  r->Add("sampler.max_offset_px", &s->max_offset_px, "");
  r->Add("sampler.max_occluders", &s->max_occluders, "");
  r->Add("sampler.occluder_probability", &s->occluder_probability, "");
  r->Add("sampler.min_visible_fraction", &s->min_visible_fraction, "");
  r->Add("sampler.min_visible_pixels", &s->min_visible_pixels, "");
  r->Add("sampler.min_correspondences", &s->min_correspondences, "");
  r->Add("sampler.max_attempts", &s->max_attempts, "");
  r->Add("sampler.color_augmentation", &s->color_augmentation, "");
  r->Add("sampler.template_level", &s->template_level, "");
  r->Add("sampler.template_distance_mm", &s->template_distance_mm, "");
  r->Add("sampler.max_uploaded_meshes", &s->max_uploaded_meshes, "");
  r->Add("sampler.inplane_mode", &s->inplane_mode, "");
  r->Add("sampler.upright_scale_deg", &s->upright_scale_deg, "");
  r->Add("sampler.inplane_deg", &s->inplane_deg, "");
  r->Add("sampler.flat_light_probability", &s->flat_light_probability, "");
  r->Add("sampler.other_views", &s->other_views, "");
  r->Add("sampler.other_view_min_deg", &s->other_view_min_deg, "");
}

void RegisterOptions(TrainOptions* o, OptionRegistry* r) {
  r->Add("ae_preset", &o->ae_preset, "");
  r->Add("architecture", &o->architecture, "");  // omitted from ToJson when null
  r->Add("init_weights", &o->init_weights, "");
  r->Add("init_weights_keep_random", &o->init_weights_keep_random, "");
  r->Add("train_ae", &o->train_ae, "");
  r->Add("ae_train_prefixes", &o->ae_train_prefixes, "");
  r->Add("train_ist", &o->train_ist, "");
  r->Add("batch_size", &o->batch_size, "");
  r->Add("steps", &o->steps, "");
  r->Add("lr_ae", &o->lr_ae, "");
  r->Add("lr_ist", &o->lr_ist, "");
  r->Add("weight_decay", &o->weight_decay, "");
  r->Add("lr_warmup_steps", &o->lr_warmup_steps, "");
  r->Add("grad_clip_norm", &o->grad_clip_norm, "");
  r->Add("bf16", &o->bf16, "");
  r->Add("seed", &o->seed, "");
  r->Add("num_threads", &o->num_threads, "");
  r->Add("checkpoint_every", &o->checkpoint_every, "");
  r->Add("log_every", &o->log_every, "");
  r->Add("progress_bar", &o->progress_bar, "");
  r->Add("mesh_source", &o->mesh_source, "");
  RegisterCorpusOptions(&o->corpus, r);
  r->Add("corpus_holdout", &o->corpus_holdout, "");
  r->Add("mesh_cache_capacity", &o->mesh_cache_capacity, "");
  RegisterSamplerOptions(&o->sampler, r);
  r->Add("queue.num_workers", &o->queue.num_workers, "");
  r->Add("queue.capacity", &o->queue.capacity, "");
  r->Add("queue.cache_dir", &o->queue.cache_dir, "");
  r->Add("loss.tau", &o->loss.tau, "");
  r->Add("loss.scale_clamp_min", &o->loss.scale_clamp_min, "");
  r->Add("loss.inplane_eps", &o->loss.inplane_eps, "");
  r->Add("loss.warmup_steps", &o->loss.warmup_steps, "");
  r->Add("loss.inplane_norm_weight", &o->loss.inplane_norm_weight, "");
  r->Add("loss.rotation_weight", &o->loss.rotation_weight, "");
  r->Add("loss.angle_rank_weight", &o->loss.angle_rank_weight, "");
  r->Add("loss.angle_rank_tau", &o->loss.angle_rank_tau, "");
  r->Add("loss.angle_rank_copies", &o->loss.angle_rank_copies, "");
  r->Add("loss.angle_rank_step_deg", &o->loss.angle_rank_step_deg, "");
  r->Add("loss.angle_rank_grid", &o->loss.angle_rank_grid, "");
  r->Add("loss.angle_rank_other_view_angles", &o->loss.angle_rank_other_view_angles, "");
  r->Add("validation.source", &o->validation.source, "");
  r->Add("validation.models_dir", &o->validation.models_dir, "");
  r->Add("validation.max_objects", &o->validation.max_objects, "");
  r->Add("validation.queries_per_object", &o->validation.queries_per_object, "");
  r->Add("validation.every", &o->validation.every, "");
  r->Add("validation.seed", &o->validation.seed, "");
  r->Add("validation.max_texture_size", &o->validation.max_texture_size, "");
}

}  // namespace

void TrainOptions::Check() const {
  GP_CHECK(batch_size >= 1) << "train option batch_size must be >= 1, got " << batch_size;
  GP_CHECK(steps >= 0) << "train option steps must be >= 0, got " << steps;
  GP_CHECK(lr_ae >= 0) << "train option lr_ae must be >= 0, got " << lr_ae;
  GP_CHECK(lr_ist >= 0) << "train option lr_ist must be >= 0, got " << lr_ist;
  GP_CHECK(weight_decay >= 0) << "train option weight_decay must be >= 0, got " << weight_decay;
  GP_CHECK(lr_warmup_steps >= 0) << "train option lr_warmup_steps must be >= 0, got " << lr_warmup_steps;
  GP_CHECK(grad_clip_norm >= 0) << "train option grad_clip_norm must be >= 0, got " << grad_clip_norm;
  GP_CHECK(num_threads >= 0) << "train option num_threads must be >= 0, got " << num_threads;
  GP_CHECK(checkpoint_every >= 1) << "train option checkpoint_every must be >= 1, got " << checkpoint_every;
  GP_CHECK(log_every >= 1) << "train option log_every must be >= 1, got " << log_every;
  GP_CHECK(train_ae || train_ist) << "train options train_ae and train_ist are both false: nothing to train";
  GP_CHECK(corpus_holdout >= 0) << "train option corpus_holdout must be >= 0, got " << corpus_holdout;
  GP_CHECK(mesh_cache_capacity >= 1) << "train option mesh_cache_capacity must be >= 1, got " << mesh_cache_capacity;
  GP_CHECK(validation.source != "corpus_holdout" || (mesh_source == "corpus" && corpus_holdout > 0))
      << "validation source \"corpus_holdout\" needs mesh_source \"corpus\" and corpus_holdout > 0";
  GP_CHECK(mesh_source == "corpus" || mesh_source == "boxes")
      << "train option mesh_source must be \"corpus\" or \"boxes\", got \"" << mesh_source << "\"";
  if (!init_weights.empty()) {
    GP_CHECK(FileExists(init_weights)) << "init_weights '" << init_weights << "' does not exist";
  }
  for (const std::string& prefix : init_weights_keep_random) {
    GP_CHECK(!init_weights.empty()) << "train option init_weights_keep_random needs init_weights";
    GP_CHECK(prefix.rfind("ae.", 0) == 0 || prefix.rfind("ist.", 0) == 0)
        << "train option init_weights_keep_random: prefix '" << prefix << "' must start with \"ae.\" or \"ist.\"";
  }
  const NetworkArchitecture arch = Architecture();
  GP_CHECK(!train_ae || arch.has_ae) << "train_ae is set but the architecture has no F_ae";
  GP_CHECK(!train_ist || arch.has_ist) << "train_ist is set but the architecture has no F_ist";
  GP_CHECK(sampler.keypoints.image_size == 224) << "train option sampler image size must be 224";
  GP_CHECK(sampler.other_views == 0 || (train_ae && loss.angle_rank_weight > 0))
      << "train option sampler.other_views = " << sampler.other_views << " serves the angle-ranking loss only: it "
      << "needs train_ae and loss.angle_rank_weight > 0";
  corpus.Check();
  sampler.Check();
  queue.Check();
  loss.Check();
  validation.Check();
}

NetworkArchitecture TrainOptions::Architecture() const {
  if (!architecture.is_null()) return NetworkArchitectureFromJson(architecture);
  NetworkArchitecture a;
  a.ae = AeNetArchitecture::Preset(ae_preset);
  a.Check();
  return a;
}

json ToJson(const TrainOptions& options) {
  TrainOptions o = options;  // the registry binds fields it could write
  OptionRegistry registry;
  RegisterOptions(&o, &registry);
  return registry.ToJson();
}

TrainOptions TrainOptionsFromJson(const json& j) {
  TrainOptions o;
  OptionRegistry registry;
  RegisterOptions(&o, &registry);
  registry.FromJson(j, "train options");
  o.init_weights = ExpandUser(o.init_weights);
  o.queue.cache_dir = ExpandUser(o.queue.cache_dir);
  o.corpus.cache_dir = ExpandUser(o.corpus.cache_dir);
  o.corpus.kicad_dir = ExpandUser(o.corpus.kicad_dir);
  o.Check();
  return o;
}

TrainOptions ReadTrainOptions(const std::string& path) {
  try {
    return TrainOptionsFromJson(ReadJsonFile(path));
  } catch (const Error& e) {
    GP_THROW() << "bad training options file '" << path << "': " << e.what();
  }
}

}  // namespace gigapose
