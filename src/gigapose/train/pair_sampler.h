#pragma once

// Training pairs (docs/REFERENCE.md §9.2-§9.4; torch-free): a query render of a corpus object in
// a random pose and the nearest template, as the reference's GigaPoseTrainSet + process_real produce them.
//
// Query: the object at a uniformly random rotation (so a random in-plane angle), a random distance (its
// diameter spans U[object_size_min_px, object_size_max_px] px) and a random 2D position, random pinhole
// intrinsics (fx U[fx_min, fx_max], fy = fx U[0.99, 1.01], principal point jittered), SHADED lighting,
// 0..max_occluders other corpus objects between the camera and the object (so masks are partial), a random
// background (smooth colour blobs + pixel noise), then the colour augmentation (augmentation.h) on the full
// image. Instances with visible fraction <= min_visible_fraction are redrawn (the reference drops
// visib_fract <= 0.1). Crop: tight box of the visible mask, RGB multiplied by the mask, CropResizePad 224.
// Template: the nearest template by viewing direction (NearestTemplateIndex over TemplatePoses(level,
// distance)) rendered as onboarding does (FLAT, black, K_T 640x480, 400 mm), cropped on its tight alpha box.
// In-plane rotation, scale and 2D shift differ naturally. GT: keypoint_sampler.h.
//
// Determinism: a pair is a pure function of (mesh source, options, sample seed); PairQueue derives the
// seed of sample i from (seed, i), so a stream is reproducible whatever the thread timing, and can resume
// at any index.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/crop.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/mesh/triangle_mesh.h"
#include "gigapose/render/renderer.h"
#include "gigapose/train/augmentation.h"
#include "gigapose/train/keypoint_sampler.h"
#include "gigapose/train/training_data.h"

namespace gigapose {

// Where pair sampling gets its meshes (mm, object frame, centred). Thread-safe.
class MeshSource {
 public:
  virtual ~MeshSource() = default;
  virtual int size() const = 0;
  virtual std::shared_ptr<const TriangleMesh> Get(int index) const = 0;
  virtual std::string Name(int index) const = 0;
};

// Meshes held in memory (tests, procedural shapes).
class InMemoryMeshSource : public MeshSource {
 public:
  explicit InMemoryMeshSource(std::vector<TriangleMesh> meshes);
  int size() const override { return static_cast<int>(meshes_.size()); }
  std::shared_ptr<const TriangleMesh> Get(int index) const override;
  std::string Name(int index) const override;

 private:
  std::vector<std::shared_ptr<const TriangleMesh>> meshes_;
};

// The cached corpus (training_data.h), loaded lazily with an LRU of `capacity` meshes.
class CorpusMeshSource : public MeshSource {
 public:
  CorpusMeshSource(std::vector<CorpusEntry> entries, int capacity = 128);
  int size() const override { return static_cast<int>(entries_.size()); }
  std::shared_ptr<const TriangleMesh> Get(int index) const override;
  std::string Name(int index) const override;

 private:
  std::vector<CorpusEntry> entries_;
  int capacity_;
  mutable std::mutex mutex_;
  mutable std::map<int, std::shared_ptr<const TriangleMesh>> cache_;
  mutable std::deque<int> order_;
};

struct PairSamplerOptions {
  int width = 640, height = 480;         // query image size (MegaPose GSO renders are 640x480)
  double fx_min = 500, fx_max = 1100;    // query focal length range (px)
  double principal_jitter_px = 20;       // cx, cy = image centre +- U(jitter)
  double object_size_min_px = 100;       // projected object diameter range (px)
  double object_size_max_px = 300;
  double max_offset_px = 120;            // object centre offset from the image centre, per axis
  int max_occluders = 2;                 // 0..max_occluders other corpus objects in front
  double occluder_probability = 0.6;     // chance of any occluder
  double min_visible_fraction = 0.1;     // web_scene_dataset: visib_fract <= 0.1 dropped
  int min_visible_pixels = 200;          // tiny instances are redrawn
  int min_correspondences = 8;           // pairs with fewer valid GT patches are redrawn
  int max_attempts = 20;                 // redraws before giving up (throws)
  bool color_augmentation = true;        // §9.4 list on the query image
  ColorAugmentationOptions augmentation;
  // The query's in-plane angle about the ray to its centre, relative to its nearest template along that ray
  // (geometry/template_poses.h InplaneAngleAlongRay): "uniform" (a uniformly random rotation: training, as the
  // reference), "upright" (a signed Laplace(0, upright_scale_deg) angle: near the templates' in-plane angle, as
  // real test poses are; LM-O test poses: median 11 deg, 70 % under 20 deg, 90 % under 45 deg), or "fixed"
  // (exactly inplane_deg: the evaluation's in-plane sweep of one scene).
  std::string inplane_mode = "uniform";
  double upright_scale_deg = 16.0;
  double inplane_deg = 0.0;
  double flat_light_probability = 0.0;   // chance of a FLAT (template-like) query light instead of SHADED
  Eigen::Vector3f light_direction = Eigen::Vector3f(0.3f, 0.5f, 1.0f);  // SHADED query light (camera frame)
  float ambient = 0.35f, light_intensity = 0.75f;
  int template_level = 1;                // 162 templates (template_config.level_templates)
  double template_distance_mm = 400.0;   // render_bop_templates.py
  // Not in the reference (0 = none): templates of the pair's object at other views, rendered as its template is,
  // whose viewing direction lies at least other_view_min_deg from the pair's template's (uniformly among those
  // of the level). The angle-ranking loss turns them and ranks them below the pair's own template
  // (LossOptions::angle_rank_weight, training_batch.h): the angle search's misses are mostly another view.
  int other_views = 0;
  double other_view_min_deg = 30.0;
  KeypointSamplerOptions keypoints;
  int max_uploaded_meshes = 64;          // per renderer: meshes kept in GPU memory
  void Check() const;
};

struct TrainingPair {
  uint64_t seed = 0;                     // the sample seed it was drawn from
  int object_index = -1;                 // into the mesh source
  int template_index = -1;               // into TemplatePoses(level, distance)
  cv::Mat query_rgb;                     // 224x224 CV_8UC3 RGB, masked (0 outside the mask)
  cv::Mat query_mask;                    // 224x224 CV_8U {0, 255}
  cv::Mat template_rgb, template_mask;   // same, for the template crop
  CropView query, templ;                 // crop masks, M, K, poses (keypoint_sampler.h)
  PatchCorrespondences correspondences;  // GT patch pairs (query slot order)
  double relative_scale = 1;             // GT s (template crop -> query crop)
  double inplane_angle = 0;              // GT theta in [0, 2 pi)
  // PairSamplerOptions::other_views templates of the same object at other views (crops as template_rgb / _mask).
  struct OtherView {
    int template_index = -1;
    cv::Mat rgb, mask;
  };
  std::vector<OtherView> other_views;
  double visible_fraction = 1;
  int num_occluders = 0;
  int attempts = 1;
};

// A full query image (the first half of a training pair, also the evaluation queries of model_eval/model_evaluation.h).
struct QueryScene {
  cv::Mat rgb;              // H x W CV_8UC3 RGB: shaded render over a random background, colour-augmented if enabled
  cv::Mat mask;             // H x W CV_8U {0, 255}: visible mask of the object (occluders cut it)
  cv::Mat depth;            // H x W CV_32F, mm (camera z), every instance
  CameraIntrinsics camera;  // random intrinsics
  Rigid3d cam_from_obj;     // ground truth, mm
  double visible_fraction = 1;
  int num_occluders = 0;
  bool flat_light = false;
};

// Draws pairs with its own renderer (create and use it on one thread: the EGL context is per thread).
class PairSampler {
 public:
  PairSampler(std::shared_ptr<const MeshSource> meshes, const PairSamplerOptions& options);
  ~PairSampler();
  TrainingPair Sample(uint64_t seed);
  // One query of mesh `object_index` (camera, pose, occluders drawn from the other meshes, background and
  // augmentation all from `rng`). Returns false, leaving *scene unspecified, when too little is visible
  // (min_visible_pixels, min_visible_fraction): the caller redraws.
  bool RenderQueryScene(int object_index, std::mt19937_64& rng, QueryScene* scene);
  const PairSamplerOptions& options() const { return options_; }
  // Changes the query in-plane distribution (PairSamplerOptions inplane_mode, upright_scale_deg, inplane_deg).
  void set_inplane_mode(const std::string& mode, double upright_scale_deg, double inplane_deg);

 private:
  void Upload(int index);
  // Renders `template_index` of mesh `object_index` as onboarding does and crops it on its tight alpha box.
  // Returns false when the object is not visible.
  bool RenderTemplateCrop(int object_index, int template_index, cv::Mat* rgb, cv::Mat* mask,
                          CropTransform* crop);
  // Renders PairSamplerOptions::other_views into pair->other_views. Returns false when one is not visible.
  bool AddOtherViews(TrainingPair* pair);
  std::shared_ptr<const MeshSource> meshes_;
  PairSamplerOptions options_;
  std::unique_ptr<Renderer> renderer_;
  std::vector<Rigid3d> templates_;
  std::deque<int> uploaded_;
};

// The seed of sample `index` of a stream seeded with `seed` (SplitMix64).
uint64_t SampleSeed(uint64_t seed, uint64_t index);

struct PairQueueOptions {
  int num_workers = 1;   // generator threads, each with its own renderer
  int capacity = 32;     // pairs generated ahead of the consumer
  // Optional on-disk cache of the stream (one file per sample index, see WritePairFile): a sample found there
  // is read instead of rendered, a rendered one is written. The caller must give a folder per stream (the
  // trainer appends a hash of everything that determines the pairs), so that runs of several candidates on
  // the same data stream render it once.
  std::string cache_dir;
  void Check() const;
};

// One pair as the cache stores it: what training consumes (both crops and masks as PNG, the GT
// correspondences, scale, in-plane angle, the other views' crops) and the sample's identity; CropView and template_points are not
// stored (a pair read back has them empty). Throws naming the file on a short or corrupt file.
void WritePairFile(const std::string& path, const TrainingPair& pair);
TrainingPair ReadPairFile(const std::string& path);

// Background generation: workers draw samples first_index, first_index + 1, ... in parallel; Next() returns
// them in index order (blocking). Worker exceptions are rethrown by Next().
class PairQueue {
 public:
  PairQueue(std::shared_ptr<const MeshSource> meshes, const PairSamplerOptions& sampler_options,
            const PairQueueOptions& queue_options, uint64_t seed, uint64_t first_index = 0);
  ~PairQueue();
  TrainingPair Next();
  uint64_t next_index() const;
  // Pairs produced per second of wall time since the start.
  double SamplesPerSecond() const;
  uint64_t cache_hits() const;  // pairs read from queue_options.cache_dir

 private:
  void Work();
  std::shared_ptr<const MeshSource> meshes_;
  PairSamplerOptions sampler_options_;
  PairQueueOptions queue_options_;
  uint64_t seed_;
  mutable std::mutex mutex_;
  std::condition_variable produced_, consumed_;
  std::map<uint64_t, TrainingPair> ready_;
  uint64_t next_to_draw_, next_to_return_;
  uint64_t produced_count_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
  uint64_t cache_hits_ = 0;
  std::vector<std::thread> workers_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace gigapose
