#include "gigapose/train/pair_sampler.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/geometry/crop.h"
#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/template_poses.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {

InMemoryMeshSource::InMemoryMeshSource(std::vector<TriangleMesh> meshes) {
  GP_CHECK(!meshes.empty()) << "InMemoryMeshSource: no mesh";
  for (TriangleMesh& m : meshes) {
    m.Check();
    meshes_.push_back(std::make_shared<const TriangleMesh>(std::move(m)));
  }
}

std::shared_ptr<const TriangleMesh> InMemoryMeshSource::Get(int index) const {
  GP_CHECK(index >= 0 && index < size()) << "InMemoryMeshSource: index " << index << " out of range " << size();
  return meshes_[index];
}

std::string InMemoryMeshSource::Name(int index) const { return "mesh_" + std::to_string(index); }

CorpusMeshSource::CorpusMeshSource(std::vector<CorpusEntry> entries, int capacity)
    : entries_(std::move(entries)), capacity_(capacity) {
  GP_CHECK(!entries_.empty()) << "CorpusMeshSource: the corpus is empty";
  GP_CHECK(capacity_ >= 1) << "CorpusMeshSource: capacity must be >= 1, got " << capacity_;
}

std::shared_ptr<const TriangleMesh> CorpusMeshSource::Get(int index) const {
  GP_CHECK(index >= 0 && index < size()) << "CorpusMeshSource: index " << index << " out of range " << size();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = cache_.find(index);
    if (it != cache_.end()) return it->second;
  }
  auto mesh = std::make_shared<const TriangleMesh>(LoadCorpusMesh(entries_[index].dir));
  std::lock_guard<std::mutex> lock(mutex_);
  if (!cache_.count(index)) {
    cache_[index] = mesh;
    order_.push_back(index);
    while (static_cast<int>(order_.size()) > capacity_) {
      cache_.erase(order_.front());
      order_.pop_front();
    }
  }
  return mesh;
}

std::string CorpusMeshSource::Name(int index) const { return entries_.at(index).id; }

void PairSamplerOptions::Check() const {
  GP_CHECK(inplane_mode == "uniform" || inplane_mode == "upright" || inplane_mode == "fixed")
      << "PairSamplerOptions.inplane_mode must be uniform, upright or fixed, got '" << inplane_mode << "'";
  GP_CHECK(other_views >= 0) << "PairSamplerOptions.other_views must be >= 0, got " << other_views;
  GP_CHECK(other_view_min_deg >= 0 && other_view_min_deg < 180)
      << "PairSamplerOptions.other_view_min_deg must be in [0, 180), got " << other_view_min_deg;
  GP_CHECK(upright_scale_deg > 0) << "PairSamplerOptions.upright_scale_deg must be > 0, got " << upright_scale_deg;
  GP_CHECK(flat_light_probability >= 0 && flat_light_probability <= 1)
      << "PairSamplerOptions.flat_light_probability must be in [0, 1], got " << flat_light_probability;
  GP_CHECK(width >= 64 && height >= 64) << "PairSamplerOptions: image size " << width << "x" << height << " too small";
  GP_CHECK(fx_min > 0 && fx_min <= fx_max) << "PairSamplerOptions: focal range [" << fx_min << ", " << fx_max
                                           << "] is invalid";
  GP_CHECK(principal_jitter_px >= 0) << "PairSamplerOptions.principal_jitter_px must be >= 0";
  GP_CHECK(object_size_min_px > 0 && object_size_min_px <= object_size_max_px)
      << "PairSamplerOptions: object size range [" << object_size_min_px << ", " << object_size_max_px
      << "] is invalid";
  GP_CHECK(max_offset_px >= 0) << "PairSamplerOptions.max_offset_px must be >= 0";
  GP_CHECK(max_occluders >= 0) << "PairSamplerOptions.max_occluders must be >= 0, got " << max_occluders;
  GP_CHECK(occluder_probability >= 0 && occluder_probability <= 1)
      << "PairSamplerOptions.occluder_probability must be in [0, 1], got " << occluder_probability;
  GP_CHECK(min_visible_fraction >= 0 && min_visible_fraction < 1)
      << "PairSamplerOptions.min_visible_fraction must be in [0, 1), got " << min_visible_fraction;
  GP_CHECK(min_correspondences >= 1) << "PairSamplerOptions.min_correspondences must be >= 1";
  GP_CHECK(max_attempts >= 1) << "PairSamplerOptions.max_attempts must be >= 1";
  GP_CHECK(max_uploaded_meshes >= 2 + max_occluders)
      << "PairSamplerOptions.max_uploaded_meshes must be >= 2 + max_occluders";
  augmentation.Check();
  keypoints.Check();
}

uint64_t SampleSeed(uint64_t seed, uint64_t index) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (index + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

namespace {

// Smooth colour blobs (a random low-resolution image upsampled) plus pixel noise.
cv::Mat RandomBackground(int width, int height, std::mt19937_64& rng) {
  std::uniform_int_distribution<int> cells(2, 48);
  const int gw = cells(rng), gh = std::max(2, gw * height / width);
  cv::Mat small(gh, gw, CV_8UC3);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int y = 0; y < gh; ++y) {
    for (int x = 0; x < gw; ++x) small.at<cv::Vec3b>(y, x) = cv::Vec3b(byte(rng), byte(rng), byte(rng));
  }
  cv::Mat background;
  cv::resize(small, background, cv::Size(width, height), 0, 0, cv::INTER_LINEAR);
  const int noise = std::uniform_int_distribution<int>(0, 40)(rng);
  if (noise > 0) {
    cv::Mat n(height, width, CV_16SC3);
    cv::RNG cv_rng(rng());
    cv_rng.fill(n, cv::RNG::UNIFORM, -noise, noise + 1);
    cv::Mat b16;
    background.convertTo(b16, CV_16SC3);
    b16 += n;
    b16.convertTo(background, CV_8UC3);
  }
  return background;
}

double Diagonal(const TriangleMesh& mesh) { return (mesh.MaxCorner() - mesh.MinCorner()).norm(); }

Eigen::Matrix3d DrawRotation(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  const double a = u(rng), b = u(rng), c = u(rng);
  return RandomRotation(a, b, c);
}

}  // namespace

PairSampler::PairSampler(std::shared_ptr<const MeshSource> meshes, const PairSamplerOptions& options)
    : meshes_(std::move(meshes)), options_(options) {
  options_.Check();
  GP_CHECK(meshes_ != nullptr && meshes_->size() >= 1) << "PairSampler: no mesh";
  RendererOptions r;
  r.width = options_.width;
  r.height = options_.height;
  r.lighting = Lighting::kShaded;
  r.light_direction = options_.light_direction.normalized();
  r.ambient = options_.ambient;
  r.light_intensity = options_.light_intensity;
  renderer_ = Renderer::Create(r);
  templates_ = TemplatePoses(options_.template_level, options_.template_distance_mm);
}

PairSampler::~PairSampler() = default;

// Least recently used first out: a scene's meshes are touched here before it renders, so with
// max_uploaded_meshes >= 2 + max_occluders (Check) none of them is removed by the upload of another.
void PairSampler::Upload(int index) {
  if (renderer_->HasMesh(index)) {
    uploaded_.erase(std::find(uploaded_.begin(), uploaded_.end(), index));
    uploaded_.push_back(index);
    return;
  }
  renderer_->AddMesh(index, *meshes_->Get(index));
  uploaded_.push_back(index);
  while (static_cast<int>(uploaded_.size()) > options_.max_uploaded_meshes) {
    renderer_->RemoveMesh(uploaded_.front());
    uploaded_.pop_front();
  }
}

void PairSampler::set_inplane_mode(const std::string& mode, double upright_scale_deg, double inplane_deg) {
  PairSamplerOptions changed = options_;
  changed.inplane_mode = mode;
  changed.upright_scale_deg = upright_scale_deg;
  changed.inplane_deg = inplane_deg;
  changed.Check();
  options_ = changed;
}

bool PairSampler::RenderQueryScene(int object_index, std::mt19937_64& rng, QueryScene* scene) {
  GP_CHECK(object_index >= 0 && object_index < meshes_->size())
      << "PairSampler: object index " << object_index << " out of range [0, " << meshes_->size() << ")";
  std::uniform_real_distribution<double> u(0, 1);
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * u(rng); };
  const int n = meshes_->size();
  const std::shared_ptr<const TriangleMesh> mesh = meshes_->Get(object_index);
  const double diameter = Diagonal(*mesh);

  // Camera and object pose.
  const double fx = uniform(options_.fx_min, options_.fx_max);
  const double fy = fx * uniform(0.99, 1.01);
  const double cx = 0.5 * options_.width + uniform(-1, 1) * options_.principal_jitter_px;
  const double cy = 0.5 * options_.height + uniform(-1, 1) * options_.principal_jitter_px;
  const CameraIntrinsics camera(fx, fy, cx, cy, options_.width, options_.height);
  const double size_px = uniform(options_.object_size_min_px, options_.object_size_max_px);
  const double z = fx * diameter / size_px;
  const double u0 = 0.5 * options_.width + uniform(-1, 1) * options_.max_offset_px;
  const double v0 = 0.5 * options_.height + uniform(-1, 1) * options_.max_offset_px;
  Rigid3d query_pose(DrawRotation(rng), Eigen::Vector3d((u0 - cx) * z / fx, (v0 - cy) * z / fy, z));
  if (options_.inplane_mode != "uniform") {
    const Rigid3d& nearest = templates_[NearestTemplateIndex(templates_, OnAxisPose(query_pose).rotation)];
    double angle = options_.inplane_deg * M_PI / 180.0;
    if (options_.inplane_mode == "upright") {
      angle = std::exponential_distribution<double>(1.0)(rng) * options_.upright_scale_deg * M_PI / 180.0;
      if (u(rng) < 0.5) angle = -angle;
    }
    query_pose = WithInplaneAngleAlongRay(query_pose, nearest, angle);
  }
  std::vector<RenderInstance> instances = {{object_index, query_pose}};

  // Occluders between the camera and the object, overlapping its silhouette.
  if (n > 1 && u(rng) < options_.occluder_probability) {
    const int count = std::uniform_int_distribution<int>(1, std::max(1, options_.max_occluders))(rng);
    for (int k = 0; k < count && options_.max_occluders > 0; ++k) {
      int other = std::uniform_int_distribution<int>(0, n - 2)(rng);
      if (other >= object_index) ++other;
      const double zo = z * uniform(0.45, 0.85);
      const double angle = uniform(0, 2 * M_PI);
      const double shift_px = uniform(0.45, 1.1) * size_px;  // centre distance, object-size units
      const double uo = u0 + shift_px * std::cos(angle), vo = v0 + shift_px * std::sin(angle);
      instances.push_back({other, Rigid3d(DrawRotation(rng), Eigen::Vector3d((uo - cx) * zo / fx,
                                                                              (vo - cy) * zo / fy, zo))});
    }
  }
  const cv::Mat background = RandomBackground(options_.width, options_.height, rng);
  ColorAugmentationReport augmentation;
  std::mt19937_64 augmentation_rng(rng());

  for (const RenderInstance& instance : instances) Upload(instance.mesh_id);
  RenderRequest request;
  request.full_masks = true;
  scene->flat_light = options_.flat_light_probability > 0 && u(rng) < options_.flat_light_probability;
  renderer_->set_lighting(scene->flat_light ? Lighting::kFlat : Lighting::kShaded);
  const RenderResult query = renderer_->Render(instances, camera, request);
  const int visible = cv::countNonZero(query.visible_masks[0]);
  const int full = cv::countNonZero(query.full_masks[0]);
  scene->visible_fraction = full > 0 ? static_cast<double>(visible) / full : 0.0;
  scene->num_occluders = static_cast<int>(instances.size()) - 1;
  if (visible < options_.min_visible_pixels || scene->visible_fraction <= options_.min_visible_fraction) {
    return false;
  }

  cv::Mat rgb = query.rgb.clone();
  background.copyTo(rgb, query.instance_ids < 0);
  if (options_.color_augmentation) rgb = AugmentColor(rgb, options_.augmentation, augmentation_rng, &augmentation);
  scene->rgb = rgb;
  scene->mask = query.visible_masks[0];
  scene->depth = query.depth;
  scene->camera = camera;
  scene->cam_from_obj = query_pose;
  return true;
}

bool PairSampler::RenderTemplateCrop(int object_index, int template_index, cv::Mat* rgb, cv::Mat* mask,
                                     CropTransform* crop) {
  renderer_->set_lighting(Lighting::kFlat);
  const RenderResult templ = renderer_->Render({{object_index, templates_[template_index]}}, TemplateCamera(),
                                               RenderRequest());
  const cv::Mat& t_mask = templ.visible_masks[0];
  if (cv::countNonZero(t_mask) == 0) return false;
  cv::Mat t_masked = cv::Mat::zeros(templ.rgb.size(), CV_8UC3);
  templ.rgb.copyTo(t_masked, t_mask);
  *crop = ComputeCropResizePad(TightBox(t_mask), options_.keypoints.image_size);
  *rgb = ApplyCropResizePad(t_masked, *crop);
  *mask = ApplyCropResizePad(t_mask, *crop);
  return true;
}

bool PairSampler::AddOtherViews(TrainingPair* pair) {
  if (options_.other_views == 0) return true;
  std::vector<int> candidates;
  const Eigen::Matrix3d& own = templates_[pair->template_index].rotation;
  for (int i = 0; i < static_cast<int>(templates_.size()); ++i) {
    if (ViewingAngleDeg(own, templates_[i].rotation) >= options_.other_view_min_deg) candidates.push_back(i);
  }
  GP_CHECK(static_cast<int>(candidates.size()) >= options_.other_views)
      << "PairSamplerOptions: only " << candidates.size() << " templates lie " << options_.other_view_min_deg
      << " deg or more from a template, fewer than other_views = " << options_.other_views;
  // Their own generator, so that the rest of the pair is the pair drawn without other views.
  std::mt19937_64 rng(pair->seed ^ 0x6a09e667f3bcc909ULL);
  std::shuffle(candidates.begin(), candidates.end(), rng);
  for (int i = 0; i < options_.other_views; ++i) {
    TrainingPair::OtherView view;
    view.template_index = candidates[i];
    CropTransform crop;
    if (!RenderTemplateCrop(pair->object_index, view.template_index, &view.rgb, &view.mask, &crop)) return false;
    pair->other_views.push_back(std::move(view));
  }
  return true;
}

TrainingPair PairSampler::Sample(uint64_t seed) {
  std::mt19937_64 rng(seed);
  const int n = meshes_->size();
  for (int attempt = 1; attempt <= options_.max_attempts; ++attempt) {
    TrainingPair pair;
    pair.seed = seed;
    pair.attempts = attempt;
    pair.object_index = std::uniform_int_distribution<int>(0, n - 1)(rng);
    QueryScene scene;
    if (!RenderQueryScene(pair.object_index, rng, &scene)) continue;
    pair.visible_fraction = scene.visible_fraction;
    pair.num_occluders = scene.num_occluders;
    const cv::Mat& mask = scene.mask;
    cv::Mat masked = cv::Mat::zeros(scene.rgb.size(), CV_8UC3);
    scene.rgb.copyTo(masked, mask);
    const int size = options_.keypoints.image_size;
    const CropTransform q_crop = ComputeCropResizePad(TightBox(mask), size);
    pair.query_rgb = ApplyCropResizePad(masked, q_crop);
    pair.query_mask = ApplyCropResizePad(mask, q_crop);
    pair.query.crop_mask = pair.query_mask;
    pair.query.crop_from_image = q_crop.crop_from_image;
    pair.query.camera = scene.camera;
    pair.query.cam_from_obj = scene.cam_from_obj;
    const Rigid3d& query_pose = scene.cam_from_obj;

    // The nearest template, rendered as onboarding does.
    pair.template_index = NearestTemplateIndex(templates_, query_pose.rotation);
    const Rigid3d& template_pose = templates_[pair.template_index];
    CropTransform t_crop;
    if (!RenderTemplateCrop(pair.object_index, pair.template_index, &pair.template_rgb, &pair.template_mask, &t_crop)) {
      continue;
    }
    pair.templ.crop_mask = pair.template_mask;
    pair.templ.crop_from_image = t_crop.crop_from_image;
    pair.templ.camera = TemplateCamera();
    pair.templ.cam_from_obj = template_pose;

    pair.correspondences = SamplePatchCorrespondences(pair.query, scene.depth, pair.templ, options_.keypoints);
    if (pair.correspondences.num_valid() < options_.min_correspondences) continue;
    pair.relative_scale = RelativeScale(pair.query, pair.templ);
    pair.inplane_angle = RelativeInplane(pair.query, pair.templ);
    if (!AddOtherViews(&pair)) continue;
    return pair;
  }
  GP_THROW() << "PairSampler: no usable pair after " << options_.max_attempts << " attempts (seed " << seed
             << "); relax min_visible_fraction / min_correspondences or check the meshes";
}

void PairQueueOptions::Check() const {
  GP_CHECK(num_workers >= 1) << "PairQueueOptions.num_workers must be >= 1, got " << num_workers;
  GP_CHECK(capacity >= 1) << "PairQueueOptions.capacity must be >= 1, got " << capacity;
}

namespace {

// Version 01: no other views; 02 adds them (a count, then each view's template index, RGB and mask).
constexpr char kPairMagic[6] = {'G', 'P', 'P', 'A', 'I', 'R'};
constexpr char kPairVersion1[2] = {'0', '1'}, kPairVersion2[2] = {'0', '2'};

class ByteWriter {
 public:
  template <typename T>
  void Put(const T& v) {
    const char* p = reinterpret_cast<const char*>(&v);
    bytes.insert(bytes.end(), p, p + sizeof(T));
  }
  void PutPng(const cv::Mat& image) {
    std::vector<uchar> png;
    GP_CHECK(cv::imencode(".png", image, png)) << "cannot encode a pair image";
    Put<uint32_t>(static_cast<uint32_t>(png.size()));
    bytes.insert(bytes.end(), png.begin(), png.end());
  }
  std::vector<char> bytes;
};

class ByteReader {
 public:
  ByteReader(const std::vector<char>& bytes, const std::string& path) : bytes_(bytes), path_(path) {}
  template <typename T>
  T Get() {
    GP_CHECK(pos_ + sizeof(T) <= bytes_.size()) << "pair file '" << path_ << "' is truncated";
    T v;
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  cv::Mat GetPng(int flags) {
    const uint32_t n = Get<uint32_t>();
    GP_CHECK(pos_ + n <= bytes_.size()) << "pair file '" << path_ << "' is truncated";
    const cv::Mat data(1, static_cast<int>(n), CV_8U, const_cast<char*>(bytes_.data() + pos_));
    pos_ += n;
    cv::Mat image = cv::imdecode(data, flags);
    GP_CHECK(!image.empty()) << "pair file '" << path_ << "' holds a corrupt image";
    return image;
  }
  bool done() const { return pos_ == bytes_.size(); }

 private:
  const std::vector<char>& bytes_;
  const std::string& path_;
  size_t pos_ = 0;
};

}  // namespace

void WritePairFile(const std::string& path, const TrainingPair& pair) {
  ByteWriter w;
  for (char ch : kPairMagic) w.Put(ch);
  for (char ch : kPairVersion2) w.Put(ch);
  w.Put<uint64_t>(pair.seed);
  w.Put<int32_t>(pair.object_index);
  w.Put<int32_t>(pair.template_index);
  w.Put<double>(pair.relative_scale);
  w.Put<double>(pair.inplane_angle);
  w.Put<double>(pair.visible_fraction);
  w.Put<int32_t>(pair.num_occluders);
  w.Put<int32_t>(pair.attempts);
  const PatchCorrespondences& c = pair.correspondences;
  // The file keeps the reference's slot layout: grid^2 slots, (-1, -1) where there is no match.
  std::vector<std::array<int16_t, 4>> slots(kPatchCount, {-1, -1, -1, -1});
  for (const PatchMatch& m : c.matches) {
    slots[m.query.index()] = {static_cast<int16_t>(m.query.x), static_cast<int16_t>(m.query.y),
                              static_cast<int16_t>(m.templ.x), static_cast<int16_t>(m.templ.y)};
  }
  w.Put<int32_t>(kPatchCount);
  w.Put<int32_t>(c.num_valid());
  for (const auto& s : slots) {
    for (int16_t v : s) w.Put<int16_t>(v);
  }
  cv::Mat bgr;
  cv::cvtColor(pair.query_rgb, bgr, cv::COLOR_RGB2BGR);
  w.PutPng(bgr);
  w.PutPng(pair.query_mask);
  cv::cvtColor(pair.template_rgb, bgr, cv::COLOR_RGB2BGR);
  w.PutPng(bgr);
  w.PutPng(pair.template_mask);
  w.Put<int32_t>(static_cast<int32_t>(pair.other_views.size()));
  for (const TrainingPair::OtherView& view : pair.other_views) {
    w.Put<int32_t>(view.template_index);
    cv::cvtColor(view.rgb, bgr, cv::COLOR_RGB2BGR);
    w.PutPng(bgr);
    w.PutPng(view.mask);
  }
  WriteBinaryFile(path, w.bytes.data(), w.bytes.size());
}

TrainingPair ReadPairFile(const std::string& path) {
  const std::vector<char> bytes = ReadBinaryFile(path);
  ByteReader r(bytes, path);
  for (char ch : kPairMagic) GP_CHECK(r.Get<char>() == ch) << "'" << path << "' is not a gigapose pair file";
  const char version[2] = {r.Get<char>(), r.Get<char>()};
  const bool v2 = std::equal(version, version + 2, kPairVersion2);
  GP_CHECK(v2 || std::equal(version, version + 2, kPairVersion1))
      << "'" << path << "' is a gigapose pair file of an unknown version '" << version[0] << version[1] << "'";
  TrainingPair pair;
  pair.seed = r.Get<uint64_t>();
  pair.object_index = r.Get<int32_t>();
  pair.template_index = r.Get<int32_t>();
  pair.relative_scale = r.Get<double>();
  pair.inplane_angle = r.Get<double>();
  pair.visible_fraction = r.Get<double>();
  pair.num_occluders = r.Get<int32_t>();
  pair.attempts = r.Get<int32_t>();
  const int32_t n = r.Get<int32_t>();
  GP_CHECK(n == kPatchCount) << "pair file '" << path << "' has " << n << " correspondence slots, not " << kPatchCount;
  PatchCorrespondences& c = pair.correspondences;
  const int32_t num_valid = r.Get<int32_t>();
  for (int32_t k = 0; k < n; ++k) {
    const int qx = r.Get<int16_t>(), qy = r.Get<int16_t>(), tx = r.Get<int16_t>(), ty = r.Get<int16_t>();
    if (qx < 0) continue;
    GP_CHECK(qx < kPatchGrid && qy < kPatchGrid && tx >= 0 && ty >= 0 && tx < kPatchGrid && ty < kPatchGrid &&
             qy * kPatchGrid + qx == k)
        << "pair file '" << path << "': slot " << k << " holds the invalid match (" << qx << ", " << qy << ") -> ("
        << tx << ", " << ty << ")";
    PatchMatch m;
    m.query = {qx, qy};
    m.templ = {tx, ty};
    c.matches.push_back(m);
  }
  GP_CHECK(c.num_valid() == num_valid) << "pair file '" << path << "' counts " << num_valid << " matches, holds "
                                       << c.num_valid();
  cv::cvtColor(r.GetPng(cv::IMREAD_COLOR), pair.query_rgb, cv::COLOR_BGR2RGB);
  pair.query_mask = r.GetPng(cv::IMREAD_GRAYSCALE);
  cv::cvtColor(r.GetPng(cv::IMREAD_COLOR), pair.template_rgb, cv::COLOR_BGR2RGB);
  pair.template_mask = r.GetPng(cv::IMREAD_GRAYSCALE);
  const int32_t other_views = v2 ? r.Get<int32_t>() : 0;
  GP_CHECK(other_views >= 0 && other_views <= 1000) << "pair file '" << path << "' has " << other_views
                                                   << " other views";
  for (int32_t i = 0; i < other_views; ++i) {
    TrainingPair::OtherView view;
    view.template_index = r.Get<int32_t>();
    cv::cvtColor(r.GetPng(cv::IMREAD_COLOR), view.rgb, cv::COLOR_BGR2RGB);
    view.mask = r.GetPng(cv::IMREAD_GRAYSCALE);
    pair.other_views.push_back(std::move(view));
  }
  GP_CHECK(r.done()) << "pair file '" << path << "' has trailing bytes";
  return pair;
}

PairQueue::PairQueue(std::shared_ptr<const MeshSource> meshes, const PairSamplerOptions& sampler_options,
                     const PairQueueOptions& queue_options, uint64_t seed, uint64_t first_index)
    : meshes_(std::move(meshes)),
      sampler_options_(sampler_options),
      queue_options_(queue_options),
      seed_(seed),
      next_to_draw_(first_index),
      next_to_return_(first_index),
      start_(std::chrono::steady_clock::now()) {
  sampler_options_.Check();
  queue_options_.Check();
  if (!queue_options_.cache_dir.empty()) CreateDirs(queue_options_.cache_dir);
  for (int i = 0; i < queue_options_.num_workers; ++i) workers_.emplace_back([this] { Work(); });
}

PairQueue::~PairQueue() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  consumed_.notify_all();
  produced_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void PairQueue::Work() {
  std::unique_ptr<PairSampler> sampler;  // created on first need (a fully cached stream renders nothing)
  while (true) {
    uint64_t index;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      consumed_.wait(lock, [&] {
        return stop_ || error_ || next_to_draw_ < next_to_return_ + static_cast<uint64_t>(queue_options_.capacity);
      });
      if (stop_ || error_) return;
      index = next_to_draw_++;
    }
    try {
      const std::string cached = queue_options_.cache_dir.empty()
                                     ? std::string()
                                     : JoinPaths(queue_options_.cache_dir, std::to_string(index) + ".pair");
      TrainingPair pair;
      const bool hit = !cached.empty() && FileExists(cached);
      if (hit) {
        pair = ReadPairFile(cached);
        GP_CHECK(pair.seed == SampleSeed(seed_, index))
            << "pair cache '" << cached << "' belongs to another stream (seed " << pair.seed << ")";
      } else {
        if (!sampler) sampler = std::make_unique<PairSampler>(meshes_, sampler_options_);
        pair = sampler->Sample(SampleSeed(seed_, index));
        if (!cached.empty()) WritePairFile(cached, pair);
      }
      std::lock_guard<std::mutex> lock(mutex_);
      ready_.emplace(index, std::move(pair));
      ++produced_count_;
      cache_hits_ += hit;
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!error_) error_ = std::current_exception();
    }
    produced_.notify_all();
  }
}

TrainingPair PairQueue::Next() {
  std::unique_lock<std::mutex> lock(mutex_);
  produced_.wait(lock, [&] { return error_ || ready_.count(next_to_return_) > 0; });
  if (ready_.count(next_to_return_) == 0 && error_) std::rethrow_exception(error_);
  TrainingPair pair = std::move(ready_[next_to_return_]);
  ready_.erase(next_to_return_);
  ++next_to_return_;
  lock.unlock();
  consumed_.notify_all();
  return pair;
}

uint64_t PairQueue::next_index() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return next_to_return_;
}

uint64_t PairQueue::cache_hits() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return cache_hits_;
}

double PairQueue::SamplesPerSecond() const {
  std::lock_guard<std::mutex> lock(mutex_);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  return seconds > 0 ? produced_count_ / seconds : 0.0;
}

}  // namespace gigapose
