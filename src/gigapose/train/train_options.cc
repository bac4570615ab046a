// The TrainOptions half of trainer.h: checks, the architecture they describe, and the JSON binding of a training
// config (every key known, unknown keys rejected).
#include "gigapose/train/trainer.h"

#include <set>
#include <string>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {
using nlohmann::json;

namespace {

// Reads fields of one JSON object and rejects keys nobody asked for.
class JsonFields {
 public:
  JsonFields(const json& j, std::string context) : j_(j), context_(std::move(context)) {
    GP_CHECK(j_.is_object()) << context_ << " must be a JSON object, got " << j_.dump();
  }
  template <typename T>
  void Get(const std::string& key, T* value) {
    used_.insert(key);
    if (!j_.contains(key)) return;
    try {
      *value = j_.at(key).get<T>();
    } catch (const json::exception& e) {
      GP_THROW() << context_ << "." << key << " has the wrong type (" << j_.at(key).dump() << "): " << e.what();
    }
  }
  const json* Sub(const std::string& key) {
    used_.insert(key);
    return j_.contains(key) ? &j_.at(key) : nullptr;
  }
  void Finish() const {
    for (const auto& item : j_.items()) {
      GP_CHECK(used_.count(item.key())) << "unknown option '" << context_ << "." << item.key() << "'";
    }
  }

 private:
  const json& j_;
  std::string context_;
  std::set<std::string> used_;
};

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

json ToJson(const TrainOptions& o) {
  json j;
  j["ae_preset"] = o.ae_preset;
  if (!o.architecture.is_null()) j["architecture"] = o.architecture;
  j["init_weights"] = o.init_weights;
  j["init_weights_keep_random"] = o.init_weights_keep_random;
  j["train_ae"] = o.train_ae;
  j["ae_train_prefixes"] = o.ae_train_prefixes;
  j["train_ist"] = o.train_ist;
  j["batch_size"] = o.batch_size;
  j["steps"] = o.steps;
  j["lr_ae"] = o.lr_ae;
  j["lr_ist"] = o.lr_ist;
  j["weight_decay"] = o.weight_decay;
  j["lr_warmup_steps"] = o.lr_warmup_steps;
  j["grad_clip_norm"] = o.grad_clip_norm;
  j["bf16"] = o.bf16;
  j["seed"] = o.seed;
  j["num_threads"] = o.num_threads;
  j["checkpoint_every"] = o.checkpoint_every;
  j["log_every"] = o.log_every;
  j["progress_bar"] = o.progress_bar;
  j["mesh_source"] = o.mesh_source;
  j["corpus"] = {{"furniture_dir", o.corpus.furniture_dir}, {"cache_dir", o.corpus.cache_dir},
                 {"excluded_categories", o.corpus.excluded_categories}, {"diameter_mm", o.corpus.diameter_mm},
                 {"max_texture_size", o.corpus.max_texture_size}, {"min_vertices", o.corpus.min_vertices},
                 {"max_meshes", o.corpus.max_meshes}};
  j["corpus_holdout"] = o.corpus_holdout;
  j["mesh_cache_capacity"] = o.mesh_cache_capacity;
  const PairSamplerOptions& s = o.sampler;
  j["sampler"] = {{"width", s.width}, {"height", s.height}, {"fx_min", s.fx_min}, {"fx_max", s.fx_max},
                  {"principal_jitter_px", s.principal_jitter_px}, {"object_size_min_px", s.object_size_min_px},
                  {"object_size_max_px", s.object_size_max_px}, {"max_offset_px", s.max_offset_px},
                  {"max_occluders", s.max_occluders}, {"occluder_probability", s.occluder_probability},
                  {"min_visible_fraction", s.min_visible_fraction}, {"min_visible_pixels", s.min_visible_pixels},
                  {"min_correspondences", s.min_correspondences}, {"max_attempts", s.max_attempts},
                  {"color_augmentation", s.color_augmentation}, {"template_level", s.template_level},
                  {"template_distance_mm", s.template_distance_mm}, {"max_uploaded_meshes", s.max_uploaded_meshes},
                  {"inplane_mode", s.inplane_mode}, {"upright_scale_deg", s.upright_scale_deg},
                  {"inplane_deg", s.inplane_deg}, {"flat_light_probability", s.flat_light_probability}};
  j["queue"] = {{"num_workers", o.queue.num_workers}, {"capacity", o.queue.capacity}, {"cache_dir", o.queue.cache_dir}};
  j["loss"] = {{"tau", o.loss.tau}, {"scale_clamp_min", o.loss.scale_clamp_min},
               {"inplane_eps", o.loss.inplane_eps}, {"warmup_steps", o.loss.warmup_steps},
               {"inplane_norm_weight", o.loss.inplane_norm_weight}};
  j["validation"] = {{"source", o.validation.source},
                     {"models_dir", o.validation.models_dir},
                     {"max_objects", o.validation.max_objects},
                     {"queries_per_object", o.validation.queries_per_object}, {"every", o.validation.every},
                     {"seed", o.validation.seed}, {"max_texture_size", o.validation.max_texture_size}};
  return j;
}

TrainOptions TrainOptionsFromJson(const json& j) {
  TrainOptions o;
  JsonFields f(j, "train");
  f.Get("ae_preset", &o.ae_preset);
  if (const json* a = f.Sub("architecture")) o.architecture = *a;
  f.Get("init_weights", &o.init_weights);
  o.init_weights = ExpandUser(o.init_weights);
  f.Get("init_weights_keep_random", &o.init_weights_keep_random);
  f.Get("train_ae", &o.train_ae);
  f.Get("ae_train_prefixes", &o.ae_train_prefixes);
  f.Get("train_ist", &o.train_ist);
  f.Get("batch_size", &o.batch_size);
  f.Get("steps", &o.steps);
  f.Get("lr_ae", &o.lr_ae);
  f.Get("lr_ist", &o.lr_ist);
  f.Get("weight_decay", &o.weight_decay);
  f.Get("lr_warmup_steps", &o.lr_warmup_steps);
  f.Get("grad_clip_norm", &o.grad_clip_norm);
  f.Get("bf16", &o.bf16);
  f.Get("seed", &o.seed);
  f.Get("num_threads", &o.num_threads);
  f.Get("checkpoint_every", &o.checkpoint_every);
  f.Get("log_every", &o.log_every);
  f.Get("progress_bar", &o.progress_bar);
  f.Get("mesh_source", &o.mesh_source);
  f.Get("corpus_holdout", &o.corpus_holdout);
  f.Get("mesh_cache_capacity", &o.mesh_cache_capacity);
  if (const json* c = f.Sub("corpus")) {
    JsonFields g(*c, "train.corpus");
    g.Get("furniture_dir", &o.corpus.furniture_dir);
    g.Get("cache_dir", &o.corpus.cache_dir);
    g.Get("excluded_categories", &o.corpus.excluded_categories);
    g.Get("diameter_mm", &o.corpus.diameter_mm);
    g.Get("max_texture_size", &o.corpus.max_texture_size);
    g.Get("min_vertices", &o.corpus.min_vertices);
    g.Get("max_meshes", &o.corpus.max_meshes);
    g.Finish();
  }
  if (const json* c = f.Sub("sampler")) {
    PairSamplerOptions& s = o.sampler;
    JsonFields g(*c, "train.sampler");
    g.Get("width", &s.width);
    g.Get("height", &s.height);
    g.Get("fx_min", &s.fx_min);
    g.Get("fx_max", &s.fx_max);
    g.Get("principal_jitter_px", &s.principal_jitter_px);
    g.Get("object_size_min_px", &s.object_size_min_px);
    g.Get("object_size_max_px", &s.object_size_max_px);
    g.Get("max_offset_px", &s.max_offset_px);
    g.Get("max_occluders", &s.max_occluders);
    g.Get("occluder_probability", &s.occluder_probability);
    g.Get("min_visible_fraction", &s.min_visible_fraction);
    g.Get("min_visible_pixels", &s.min_visible_pixels);
    g.Get("min_correspondences", &s.min_correspondences);
    g.Get("max_attempts", &s.max_attempts);
    g.Get("color_augmentation", &s.color_augmentation);
    g.Get("template_level", &s.template_level);
    g.Get("template_distance_mm", &s.template_distance_mm);
    g.Get("max_uploaded_meshes", &s.max_uploaded_meshes);
    g.Get("inplane_mode", &s.inplane_mode);
    g.Get("upright_scale_deg", &s.upright_scale_deg);
    g.Get("inplane_deg", &s.inplane_deg);
    g.Get("flat_light_probability", &s.flat_light_probability);
    g.Finish();
  }
  if (const json* c = f.Sub("queue")) {
    JsonFields g(*c, "train.queue");
    g.Get("num_workers", &o.queue.num_workers);
    g.Get("capacity", &o.queue.capacity);
    g.Get("cache_dir", &o.queue.cache_dir);
    o.queue.cache_dir = ExpandUser(o.queue.cache_dir);
    g.Finish();
  }
  if (const json* c = f.Sub("loss")) {
    JsonFields g(*c, "train.loss");
    g.Get("tau", &o.loss.tau);
    g.Get("scale_clamp_min", &o.loss.scale_clamp_min);
    g.Get("inplane_eps", &o.loss.inplane_eps);
    g.Get("warmup_steps", &o.loss.warmup_steps);
    g.Get("inplane_norm_weight", &o.loss.inplane_norm_weight);
    g.Finish();
  }
  if (const json* c = f.Sub("validation")) {
    JsonFields g(*c, "train.validation");
    g.Get("source", &o.validation.source);
    g.Get("models_dir", &o.validation.models_dir);
    g.Get("max_objects", &o.validation.max_objects);
    g.Get("queries_per_object", &o.validation.queries_per_object);
    g.Get("every", &o.validation.every);
    g.Get("seed", &o.validation.seed);
    g.Get("max_texture_size", &o.validation.max_texture_size);
    g.Finish();
  }
  f.Finish();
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
