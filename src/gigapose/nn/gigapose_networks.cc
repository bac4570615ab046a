#include "gigapose/nn/gigapose_networks.h"

#include <algorithm>
#include <mutex>
#include <sstream>
#include <thread>

#include <omp.h>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "gigapose/nn/ae_net.h"
#include "gigapose/nn/dnnl_linear.h"
#include "gigapose/nn/ist_net.h"
#include "gigapose/nn/preprocess.h"
#include "gigapose/nn/weight_file.h"
#include "gigapose/util/check.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/worker_pool.h"

namespace gigapose {

void NetworkOptions::Check() const {
  GP_CHECK(device == "cpu" || device == "cuda") << "network device '" << device << "' is not one of cpu, cuda";
  GP_CHECK(batch_size > 0) << "network batch size " << batch_size << " must be > 0";
  GP_CHECK(num_threads >= 0) << "network num_threads " << num_threads << " must be >= 0 (0 = all cores)";
  GP_CHECK(!(bf16 && force_fp32)) << "network options bf16 and force_fp32 are both set";
}

namespace {

// The inference settings a weight file recommends in its provenance (measured with it), else these defaults.
struct InferenceRecommendations {
  int query_rotations = 1;           // provenance "query_rotations"
  int canonical_inplane = 0;         // provenance "canonical_inplane" (true = 1 crop, false = 0 = off)
  bool coarse_improvements = false;  // provenance "coarse_improvements"
  int angle_search = 0;              // provenance "angle_search" (0 = off)
};

// The recommendations of `weights`; a key the file lacks keeps its default. Throws naming the file and the value
// on a value out of range.
InferenceRecommendations ReadRecommendations(const WeightFile& weights, const std::string& weights_path) {
  InferenceRecommendations recommended;
  if (!weights.provenance.is_object()) return recommended;
  // The value of `key` checked by `valid` (which `expected` describes); null when the file has none.
  const auto read = [&](const char* key, bool (*valid)(const nlohmann::json&), const char* expected) {
    const nlohmann::json* value = weights.provenance.contains(key) ? &weights.provenance.at(key) : nullptr;
    GP_CHECK(value == nullptr || valid(*value)) << "weight file '" << weights_path << "': provenance " << key
                                                << " must be " << expected << ", got " << value->dump();
    return value;
  };
  if (const nlohmann::json* r = read(
          "query_rotations",
          [](const nlohmann::json& v) { return v.is_number_integer() && v.get<int>() >= 1 && v.get<int>() <= 64; },
          "an integer in [1, 64]")) {
    recommended.query_rotations = r->get<int>();
  }
  if (const nlohmann::json* r = read(
          "canonical_inplane",
          [](const nlohmann::json& v) {
            return v.is_boolean() || (v.is_number_integer() && v.get<int>() >= 0 && v.get<int>() <= 16);
          },
          "true, false or a number of canonical crops in [0, 16]")) {
    recommended.canonical_inplane = r->is_boolean() ? (r->get<bool>() ? 1 : 0) : r->get<int>();
  }
  if (const nlohmann::json* r = read(
          "coarse_improvements", [](const nlohmann::json& v) { return v.is_boolean(); }, "true or false")) {
    recommended.coarse_improvements = r->get<bool>();
  }
  if (const nlohmann::json* r = read(
          "angle_search",
          [](const nlohmann::json& v) {
            return v.is_number_integer() && (v.get<int>() == 0 || (v.get<int>() >= 2 && v.get<int>() <= 64));
          },
          "0 or an integer in [2, 64]")) {
    recommended.angle_search = r->get<int>();
  }
  return recommended;
}

}  // namespace

struct GigaPoseNetworks::Impl {
  NetworkArchitecture architecture;
  NetworkOptions options;
  std::string hash;
  InferenceRecommendations recommended;  // the file's measured recommendations (provenance)
  torch::Device device = torch::kCPU;
  torch::ScalarType dtype = torch::kFloat32;
  std::shared_ptr<AeNetworkImpl> ae;  // DINOv2 ViT or ResNet (ae_network.h)
  IstNet ist{nullptr};
  std::mutex mutex;  // serialises the calls (a RunConcurrently holds it for its tasks)
  // NetworkOptions::inter_op: one worker per intra-op thread, each running its forwards on one intra-op thread.
  std::unique_ptr<WorkerPool> workers;

  void StartWorkers() {
    const int threads = at::get_num_threads();
    if (!options.inter_op || options.device != "cpu" || threads < 2) return;
    workers = std::make_unique<WorkerPool>(threads, [] {
      at::internal::lazy_init_num_threads();  // LibTorch's per-thread set-up first (it sets the process's count)
      omp_set_num_threads(1);                 // then one intra-op thread for this worker
    });
  }

  // The lock a call takes: none inside a RunConcurrently task, whose caller holds it.
  std::unique_lock<std::mutex> Lock() {
    if (workers && workers->IsWorkerThread()) return std::unique_lock<std::mutex>();
    return std::unique_lock<std::mutex>(mutex);
  }

  void Build() {
    if (architecture.has_ae) ae = MakeAeNetwork(architecture.ae);
    if (architecture.has_ist) ist = IstNet(architecture.ist);
  }

  at::MemoryFormat memory_format() const {
    return options.channels_last ? at::MemoryFormat::ChannelsLast : at::MemoryFormat::Contiguous;
  }

  // Moves the modules to the device and dtype, with every 4-D parameter (convolution weights) in memory_format().
  void Place() {
    dtype = options.bf16 ? torch::kBFloat16 : torch::kFloat32;
    device = options.device == "cuda" ? torch::Device(torch::kCUDA) : torch::Device(torch::kCPU);
    auto place = [&](torch::nn::Module& module) {
      module.eval();
      module.to(device, dtype);
      for (torch::Tensor& p : module.parameters()) {
        if (p.dim() == 4) p.set_data(p.contiguous(memory_format()));
      }
    };
    if (ae) {
      place(*ae);
      ae->ClearCache();
    }
    if (ist) place(*ist);
  }

  torch::Tensor Input(const float* chw, int64_t n) const {
    return torch::from_blob(const_cast<float*>(chw), {n, 3, kCropSize, kCropSize}, torch::kFloat32)
        .to(device, dtype)
        .contiguous(memory_format());
  }

  template <typename Fn>
  Features Run(const float* chw, int n, int channels, int preferred_batch, const char* what, Fn&& net,
               int grid = kPatchGrid) {
    GP_CHECK(n >= 0) << what << ": negative image count " << n;
    GP_CHECK(n == 0 || chw != nullptr) << what << ": null input for " << n << " images";
    Features out;
    out.n = n, out.c = channels, out.h = grid, out.w = grid;
    out.data.resize(static_cast<size_t>(n) * out.map_size());
    const std::unique_lock<std::mutex> lock = Lock();
    const size_t image_floats = 3 * static_cast<size_t>(kCropSize) * kCropSize;
    const int batch = preferred_batch > 0 ? std::min(options.batch_size, preferred_batch) : options.batch_size;
    // Images [first, first + count) in forwards of up to `batch`.
    const auto forward = [&](int first, int count) {
      c10::InferenceMode guard;
      for (int start = first; start < first + count; start += batch) {
        const int size = std::min(batch, first + count - start);
        const torch::Tensor f = net(Input(chw + start * image_floats, size)).to(torch::kCPU, torch::kFloat32).contiguous();
        GP_CHECK(f.dim() == 4 && f.size(1) == channels && f.size(2) == grid && f.size(3) == grid)
            << what << ": the network produced " << f.sizes() << ", expected " << size << " x " << channels << " x "
            << grid << " x " << grid;
        std::copy_n(f.data_ptr<float>(), f.numel(), out.data.data() + start * out.map_size());
      }
    };
    if (n < 2 || !workers || workers->IsWorkerThread()) {
      forward(0, n);
      return out;
    }
    // Inter-op: the images split into one contiguous share per worker.
    const int parts = std::min(workers->size(), n);
    std::vector<std::function<void()>> tasks;
    for (int p = 0; p < parts; ++p) {
      const int first = n * p / parts, last = n * (p + 1) / parts;
      tasks.push_back([&forward, first, last] { forward(first, last - first); });
    }
    workers->Run(tasks);
    return out;
  }
};

namespace {

// The options that are LibTorch-process-wide: intra-op threads and the float32 linear-layer backend.
void ApplyProcessSettings(const NetworkOptions& options) {
  SetDnnlLinearEnabled(options.dnnl_linear);
  const int threads = options.num_threads > 0 ? options.num_threads
                                               : std::max(1u, std::thread::hardware_concurrency());
  if (at::get_num_threads() != threads) at::set_num_threads(threads);
}

void CheckDevice(const NetworkOptions& options) {
  options.Check();
  if (options.device == "cuda") {
    GP_CHECK(torch::cuda::is_available()) << "device 'cuda' requested but CUDA is not available in this build "
                                             "(LibTorch without CUDA support, or no GPU); use --device cpu";
  }
}

std::vector<float> ImagesToChw(const std::vector<cv::Mat>& images) {
  std::vector<float> chw;
  chw.reserve(images.size() * 3 * kCropSize * kCropSize);
  for (size_t i = 0; i < images.size(); ++i) {
    try {
      HwcToChw(images[i], kCropSize, &chw);
    } catch (const Error& e) {
      GP_THROW() << "network input image " << i << ": " << e.what();
    }
  }
  return chw;
}

}  // namespace

GigaPoseNetworks::GigaPoseNetworks(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
GigaPoseNetworks::~GigaPoseNetworks() = default;

std::unique_ptr<GigaPoseNetworks> GigaPoseNetworks::Load(const std::string& weights_path,
                                                         const NetworkOptions& options) {
  CheckDevice(options);
  ApplyProcessSettings(options);
  WeightFile weights = ReadWeightFile(weights_path);
  auto impl = std::make_unique<Impl>();
  impl->architecture = weights.architecture;
  impl->options = options;
  if (!options.force_fp32 && weights.provenance.is_object() &&
      weights.provenance.value("inference_dtype", std::string()) == "bf16") {
    impl->options.bf16 = true;  // the file's measured recommendation
  }
  impl->hash = weights.hash;
  impl->recommended = ReadRecommendations(weights, weights_path);
  impl->Build();
  std::set<std::string> consumed;
  if (impl->ae) LoadModuleTensors(*impl->ae, weights.tensors, "ae.", weights_path, &consumed);
  if (impl->ist) LoadModuleTensors(*impl->ist, weights.tensors, "ist.", weights_path, &consumed);
  for (const auto& item : weights.tensors) {
    GP_CHECK(consumed.count(item.first)) << "weight file '" << weights_path << "': tensor '" << item.first
                                         << "' was not used by the networks";
  }
  weights.tensors.clear();  // free the file's copy before converting
  impl->Place();
  impl->StartWorkers();
  auto nets = std::unique_ptr<GigaPoseNetworks>(new GigaPoseNetworks(std::move(impl)));
  GP_LOG(INFO) << "loaded networks from '" << weights_path << "': " << nets->Description();
  return nets;
}

std::unique_ptr<GigaPoseNetworks> GigaPoseNetworks::CreateRandom(const NetworkArchitecture& architecture,
                                                                 const NetworkOptions& options, uint64_t seed) {
  CheckDevice(options);
  architecture.Check();
  ApplyProcessSettings(options);
  auto impl = std::make_unique<Impl>();
  impl->architecture = architecture;
  impl->options = options;
  impl->hash = "random-" + std::to_string(seed);
  torch::manual_seed(seed);
  impl->Build();
  if (impl->ae) impl->ae->InitRandom();
  if (impl->ist) impl->ist->InitRandom();
  impl->Place();
  impl->StartWorkers();
  return std::unique_ptr<GigaPoseNetworks>(new GigaPoseNetworks(std::move(impl)));
}

void GigaPoseNetworks::RunConcurrently(const std::vector<std::function<void()>>& tasks) const {
  if (!impl_->workers || impl_->workers->IsWorkerThread()) {
    for (const std::function<void()>& task : tasks) task();  // each call takes the lock itself
    return;
  }
  const std::unique_lock<std::mutex> lock = impl_->Lock();  // the tasks' calls run without it
  impl_->workers->Run(tasks);
}

int GigaPoseNetworks::inter_op_workers() const { return impl_->workers ? impl_->workers->size() : 0; }

Features GigaPoseNetworks::AeFeatures(const float* chw, int n) const {
  GP_CHECK(impl_->ae) << "these weights have no F_ae network";
  AeNetworkImpl& ae = *impl_->ae;
  return impl_->Run(chw, n, impl_->architecture.ae.embed_dim, ae.PreferredBatchSize(), "F_ae",
                    [&](const torch::Tensor& x) { return ae.AeFeatures(x); });
}

Features GigaPoseNetworks::AeFeaturesOnGrid(const float* chw, int n, int grid) const {
  GP_CHECK(impl_->ae) << "these weights have no F_ae network";
  AeNetworkImpl& ae = *impl_->ae;
  return impl_->Run(chw, n, impl_->architecture.ae.embed_dim, ae.PreferredBatchSize(), "F_ae",
                    [&](const torch::Tensor& x) { return ae.AeFeaturesOnGrid(x, grid); }, grid);
}

Features GigaPoseNetworks::AeFeatures(const std::vector<cv::Mat>& images) const {
  const std::vector<float> chw = ImagesToChw(images);
  return AeFeatures(chw.data(), static_cast<int>(images.size()));
}

Features GigaPoseNetworks::IstFeatures(const float* chw, int n) const {
  GP_CHECK(impl_->ist) << "these weights have no F_ist (ISTNet) network";
  GP_CHECK(impl_->architecture.ist.input_size / 16 == kPatchGrid)
      << "ISTNet input_size " << impl_->architecture.ist.input_size << " does not give a 16x16 feature grid";
  IstNet& ist = impl_->ist;
  return impl_->Run(chw, n, impl_->architecture.ist.descriptor_size, /*preferred_batch=*/0, "F_ist",
                    [&](const torch::Tensor& x) { return ist->backbone->forward(x); });
}

Features GigaPoseNetworks::IstFeatures(const std::vector<cv::Mat>& images) const {
  const std::vector<float> chw = ImagesToChw(images);
  return IstFeatures(chw.data(), static_cast<int>(images.size()));
}

void GigaPoseNetworks::RegressInference(const Features& query, int query_map, const Features& templates,
                                        int template_map, std::vector<PatchMatch>* matches) const {
  GP_CHECK(impl_->ist) << "these weights have no F_ist (ISTNet) network";
  const int c = impl_->architecture.ist.descriptor_size;
  for (const Features* f : {&query, &templates}) {
    GP_CHECK(f->c == c && f->h > 0 && f->w > 0 && f->data.size() == static_cast<size_t>(f->n) * f->map_size())
        << "regressor features must be n x " << c << " x h x w with matching data, got " << f->n << " x " << f->c
        << " x " << f->h << " x " << f->w << " (" << f->data.size() << " floats)";
  }
  GP_CHECK(query_map >= 0 && query_map < query.n && template_map >= 0 && template_map < templates.n)
      << "query map " << query_map << " / template map " << template_map << " out of range (" << query.n
      << " query, " << templates.n << " template maps)";
  RegressionMaps job;
  job.query = query.map(query_map);
  job.templ = templates.map(template_map);
  job.h = query.h;
  job.w = query.w;
  job.matches = matches;
  GP_CHECK(templates.h == query.h && templates.w == query.w)
      << "regressor maps differ in size: query " << query.h << " x " << query.w << ", templates " << templates.h
      << " x " << templates.w;
  RegressInferenceBatch({job});
}

void GigaPoseNetworks::RegressInferenceBatch(const std::vector<RegressionMaps>& jobs) const {
  GP_CHECK(impl_->ist) << "these weights have no F_ist (ISTNet) network";
  const int c = impl_->architecture.ist.descriptor_size;
  int64_t n = 0;
  for (const RegressionMaps& job : jobs) {
    GP_CHECK(job.query && job.templ && job.matches && job.h > 0 && job.w > 0) << "regression job without maps";
    for (size_t i = 0; i < job.matches->size(); ++i) {
      const PatchMatch& m = (*job.matches)[i];
      GP_CHECK(m.query.x >= 0 && m.query.y >= 0 && m.templ.x >= 0 && m.templ.y >= 0 && m.query.x < job.w &&
               m.query.y < job.h && m.templ.x < job.w && m.templ.y < job.h)
          << "match " << i << ": patch (" << m.query.x << ", " << m.query.y << ") / (" << m.templ.x << ", "
          << m.templ.y << ") outside the feature grid";
    }
    n += static_cast<int64_t>(job.matches->size());
  }
  if (n == 0) return;
  // Regressor input = [query feature, template feature] (reference: cat([tar_feat, src_feat])).
  torch::Tensor input = torch::empty({n, 2 * c}, torch::kFloat32);
  float* row = input.data_ptr<float>();
  for (const RegressionMaps& job : jobs) {
    const size_t plane = static_cast<size_t>(job.h) * job.w;
    for (const PatchMatch& m : *job.matches) {
      const size_t q = static_cast<size_t>(m.query.y) * job.w + m.query.x;
      const size_t t = static_cast<size_t>(m.templ.y) * job.w + m.templ.x;
      for (int k = 0; k < c; ++k) row[k] = job.query[k * plane + q];
      for (int k = 0; k < c; ++k) row[c + k] = job.templ[k * plane + t];
      row += 2 * c;
    }
  }
  const std::unique_lock<std::mutex> lock = impl_->Lock();
  c10::InferenceMode guard;
  const RegressorOutput r = impl_->ist->regressor->forward(input.to(impl_->device, impl_->dtype), false);
  const torch::Tensor scale = r.scale.to(torch::kCPU, torch::kFloat32).contiguous();
  const torch::Tensor cos_sin = r.cos_sin.to(torch::kCPU, torch::kFloat32).contiguous();
  const float* scale_data = scale.data_ptr<float>();
  const float* cos_sin_data = cos_sin.data_ptr<float>();
  int64_t v = 0;
  for (const RegressionMaps& job : jobs) {
    for (PatchMatch& m : *job.matches) {
      m.scale = scale_data[v];
      m.cos = cos_sin_data[2 * v];
      m.sin = cos_sin_data[2 * v + 1];
      ++v;
    }
  }
}

std::string GigaPoseNetworks::Save(const std::string& path, const nlohmann::json& provenance) const {
  const std::unique_lock<std::mutex> lock = impl_->Lock();
  WeightFile weights;
  weights.architecture = impl_->architecture;
  weights.provenance = provenance;
  if (impl_->ae) {
    for (auto& item : ModuleTensors(*impl_->ae, "ae.")) weights.tensors.insert(item);
  }
  if (impl_->ist) {
    for (auto& item : ModuleTensors(*impl_->ist, "ist.")) weights.tensors.insert(item);
  }
  return WriteWeightFile(path, weights);
}

const NetworkArchitecture& GigaPoseNetworks::architecture() const { return impl_->architecture; }
const NetworkOptions& GigaPoseNetworks::options() const { return impl_->options; }
const std::string& GigaPoseNetworks::weights_hash() const { return impl_->hash; }
int GigaPoseNetworks::recommended_query_rotations() const { return impl_->recommended.query_rotations; }
int GigaPoseNetworks::recommended_canonical_inplane() const { return impl_->recommended.canonical_inplane; }
bool GigaPoseNetworks::recommended_coarse_improvements() const { return impl_->recommended.coarse_improvements; }
int GigaPoseNetworks::recommended_angle_search() const { return impl_->recommended.angle_search; }

std::string GigaPoseNetworks::Description() const {
  std::ostringstream s;
  s.precision(4);
  const NetworkArchitecture& a = impl_->architecture;
  if (a.has_ae && a.ae.type == "mobilenet_v2") {
    s << "F_ae MobileNetV2 width=" << a.ae.width_multiplier << " cut=block_" << a.ae.cut_block << " D="
      << a.ae.embed_dim << " (" << NumParameters(a.ae) / 1e6 << "M params)";
  } else if (a.has_ae && !a.ae.is_vit()) {
    s << "F_ae ResNet dims=[" << a.ae.block_dims[0] << "," << a.ae.block_dims[1] << "," << a.ae.block_dims[2] << ","
      << a.ae.block_dims[3] << "] D=" << a.ae.embed_dim << " (" << NumParameters(a.ae) / 1e6 << "M params)";
  } else if (a.has_ae) {
    s << "F_ae DINOv2 ViT D=" << a.ae.embed_dim << " depth=" << a.ae.depth << " heads=" << a.ae.num_heads
      << " patch=" << a.ae.patch_size << " ffn=" << a.ae.ffn_layer << ":" << a.ae.ffn_hidden << " ("
      << NumParameters(a.ae) / 1e6 << "M params)";
  }
  if (a.has_ist) {
    if (a.has_ae) s << "; ";
    s << "F_ist ResNet dims=[" << a.ist.block_dims[0] << "," << a.ist.block_dims[1] << "," << a.ist.block_dims[2]
      << "," << a.ist.block_dims[3] << "] descriptor=" << a.ist.descriptor_size << " hidden=" << a.ist.hidden_dim
      << " (" << NumParameters(a.ist) / 1e6 << "M params)";
  }
  s << "; " << impl_->options.device << (impl_->options.bf16 ? " bf16" : " fp32") << ", " << at::get_num_threads()
    << " threads";
  if (impl_->workers) s << " (inter-op: " << impl_->workers->size() << " single-threaded workers)";
  return s.str();
}

}  // namespace gigapose
