#include "gigapose/pipeline/pose_estimator.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <map>
#include <numeric>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/geometry/sim2.h"
#include "gigapose/geometry/template_poses.h"
#include "gigapose/nn/preprocess.h"
#include "gigapose/pipeline/angle_search.h"
#include "gigapose/pipeline/network_backend.h"
#include "gigapose/pipeline/rotated_crop.h"
#include "gigapose/retrieval/cell_aligned_similarity.h"
#include "gigapose/util/check.h"
#include "gigapose/util/progress_bar.h"
#include "gigapose/util/timer.h"

namespace gigapose {
namespace {

// Canonical crops (PoseEstimatorOptions::canonical_inplane) closer in angle than this are one crop.
constexpr double kCanonicalSeparationDeg = 10.0;

// A sparse template depth image holding, at the pixels the PnP variant reads (inv(M_T) * 14 * patch), the
// depth of the stored template patch points: the bank keeps patch_xyz instead of 162 full depth maps.
cv::Mat SparseTemplateDepth(const TemplateBank& bank, int n) {
  const CameraIntrinsics& camera = bank.template_camera;
  cv::Mat depth = cv::Mat::zeros(camera.height, camera.width, CV_32F);
  const Eigen::Matrix3d image_from_crop = InverseCropTransform(bank.crop_from_image[n]);
  for (int p = 0; p < kPatchCount; ++p) {
    const float* xyz = bank.patch_xyz.data() + (static_cast<size_t>(n) * kPatchCount + p) * 3;
    if (std::isnan(xyz[0])) continue;
    const Eigen::Vector3d point_in_cam = bank.poses[n] * Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
    const Eigen::Vector3d px = image_from_crop * Eigen::Vector3d(14.0 * (p % kPatchGrid), 14.0 * (p / kPatchGrid), 1.0);
    const int u = static_cast<int>(std::floor(px.x())), v = static_cast<int>(std::floor(px.y()));
    if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) continue;
    depth.at<float>(v, u) = static_cast<float>(point_in_cam.z());
  }
  return depth;
}

// The sizes and up to 4096 evenly spaced feature values (their bits) of a bank, hashed (FNV-1a): two banks of
// different objects differ; computing it costs microseconds.
uint64_t BankFingerprint(const TemplateBank& bank) {
  uint64_t h = 1469598103934665603ULL;
  auto mix = [&h](uint64_t v) {
    for (int byte = 0; byte < 8; ++byte) {
      h ^= (v >> (8 * byte)) & 0xff;
      h *= 1099511628211ULL;
    }
  };
  mix(static_cast<uint64_t>(bank.num_templates));
  mix(static_cast<uint64_t>(bank.ae_dim));
  const size_t n = bank.ae_features.size();
  mix(n);
  const size_t step = std::max<size_t>(1, n / 4096);
  for (size_t i = 0; i < n; i += step) {
    uint32_t bits;
    std::memcpy(&bits, &bank.ae_features[i], sizeof(bits));
    mix(bits);
  }
  for (size_t i = 0; i < bank.patch_masks.size(); i += std::max<size_t>(1, bank.patch_masks.size() / 512)) {
    mix(bank.patch_masks[i]);
  }
  return h;
}

// A view of `num_maps` contiguous feature maps [channels][grid][grid].
FeatureMapsView MapsView(const float* data, int num_maps, int channels, int grid) {
  return FeatureMapsView{data, num_maps, channels, grid};
}

// The similarity options of the angle search on a grid x grid cell grid: the cycle radius scaled to it, top-1.
LocalSimilarityOptions CoarseGridSimilarity(LocalSimilarityOptions options, int grid) {
  options.image_size = options.patch_size * grid;
  options.patch_threshold = std::max(1, static_cast<int>(std::lround(options.patch_threshold * grid / 16.0)));
  options.k = 1;
  return options;
}

}  // namespace

// The detection's query crops: index 0 is the reference crop, 1..N-1 the in-plane rotated ones.
struct PoseEstimator::Query {
  BoxXyxy box;
  cv::Mat image_mask;                          // H x W CV_8U, non-zero = object
  cv::Mat masked_rgba;                         // MaskedRgba(image, image_mask), for the rotated crops
  std::vector<CropInput> crops;
  std::vector<double> angles_deg;
  std::vector<Eigen::Matrix3d> crop_from_image;
  std::vector<Eigen::Matrix3d> detection_crop_from_crop;  // crop k pixels -> crop 0 pixels
  std::vector<std::vector<uint8_t>> patch_masks;
  // Crop 0 stays the detection's frame but is not searched (angle_search_keep_crop0 off and the search chose
  // another angle): its F_ae is not computed and its search holds no scores.
  bool skip_crop0 = false;
  // What the passes computed per crop, so that a second pass (canonical_inplane) computes only the crops it adds.
  int encoded = 0;                             // crops 0 .. encoded - 1 have their F_ae in ae
  std::vector<float> ae;                       // [encoded][D][16][16] F_ae (zeros for a skipped crop 0)
  std::vector<LocalSimilarityReport> searches;  // the patch-level search of each crop searched
  std::map<int, std::vector<float>> ist;        // crop -> [D_ist][16][16] F_ist (EncodeCrops, RegressCandidates)
  std::map<std::pair<int, int>, std::vector<PatchMatch>> regressed;  // (crop, template) -> matches with the heads
};

// The retrieval merged over the query crops: the top-K templates, each with the crop it scored best in.
struct PoseEstimator::Retrieval {
  std::vector<RetrievalCandidate> candidates;
  std::vector<int> crop_of;
};

PoseEstimator::PoseEstimator(const PoseEstimatorOptions& options, std::shared_ptr<FeatureBackend> backend)
    : options_(options), backend_(std::move(backend)) {
  options_.Check();
  GP_CHECK(backend_ != nullptr) << "PoseEstimator needs a feature backend";
}

std::unique_ptr<PoseEstimator> PoseEstimator::Create(const PoseEstimatorOptions& options) {
  GP_CHECK(!options.weights.empty()) << "PoseEstimatorOptions.weights is empty: name a weight file (--weights)";
  options.Check();
  return Create(options, std::make_shared<NetworkBackend>(options.weights, options.network));
}

std::unique_ptr<PoseEstimator> PoseEstimator::Create(const PoseEstimatorOptions& options,
                                                     std::shared_ptr<FeatureBackend> backend) {
  return std::unique_ptr<PoseEstimator>(new PoseEstimator(options, std::move(backend)));
}

int PoseEstimator::query_rotations() const {
  if (options_.query_rotations > 0) return options_.query_rotations;
  const int recommended = backend_->RecommendedQueryRotations();
  return options_.coarse.method == CoarsePoseMethod::kPnp ? 1 : std::max(1, recommended);
}

LocalSimilarityOptions PoseEstimator::similarity_options() const {
  LocalSimilarityOptions similarity = options_.similarity;
  similarity.bf16 = options_.similarity_bf16 == 1 || (options_.similarity_bf16 == -1 && backend_->RunsInBf16());
  return similarity;
}

CoarsePoseOptions PoseEstimator::coarse_options() const {
  CoarsePoseOptions coarse = options_.coarse;
  const bool on = options_.coarse_improvements == 1 ||
                  (options_.coarse_improvements == -1 && backend_->RecommendedCoarseImprovements());
  if (on) coarse.ransac.refine_translation = coarse.recovery.correct_off_axis = true;
  return coarse;
}

int PoseEstimator::canonical_crops() const {
  if (options_.coarse.method == CoarsePoseMethod::kPnp) return 0;
  if (options_.canonical_inplane >= 0) return options_.canonical_inplane;
  return std::clamp(backend_->RecommendedCanonicalInplane(), 0, options_.similarity.k);
}

int PoseEstimator::angle_search() const {
  if (options_.coarse.method == CoarsePoseMethod::kPnp) return 0;
  if (options_.angle_search >= 0) return options_.angle_search;
  return backend_->RecommendedAngleSearch();
}

TemplateBank PoseEstimator::Onboard(const TriangleMesh& mesh, const std::string& mesh_path,
                                    OnboardingReport* report) {
  OnboardingReport local_report;
  OnboardingReport& r = report ? *report : local_report;
  TemplateBank bank = OnboardObject(mesh, mesh_path, *backend_, options_.onboarding, &r);
  if (angle_search() > 0) {
    r.search_index_seconds = Prepare(bank);
    r.total_seconds += r.search_index_seconds;
  }
  return bank;
}

double PoseEstimator::Prepare(const TemplateBank& bank) {
  Timer timer;
  IndexFor(bank);
  if (angle_search() > 0) AngleSearchIndexFor(bank);
  return timer.ElapsedSeconds();
}

const TemplateIndex& PoseEstimator::CachedIndexFor(std::map<const float*, CachedIndex>* cache, const TemplateBank& bank,
                                                   const std::function<std::unique_ptr<TemplateIndex>()>& build) {
  const uint64_t fingerprint = BankFingerprint(bank);
  auto it = cache->find(bank.ae_features.data());
  if (it != cache->end() && it->second.fingerprint == fingerprint &&
      it->second.bank_templates == bank.num_templates && it->second.bank_ae_dim == bank.ae_dim) {
    it->second.last_use = ++index_uses_;
    return *it->second.index;
  }
  if (it == cache->end() && static_cast<int>(cache->size()) >= kMaxCachedBanks) {
    cache->erase(std::min_element(cache->begin(), cache->end(), [](const auto& a, const auto& b) {
      return a.second.last_use < b.second.last_use;
    }));
  }
  CachedIndex& cached = (*cache)[bank.ae_features.data()];
  cached = CachedIndex{fingerprint, bank.num_templates, bank.ae_dim, ++index_uses_, build()};
  return *cached.index;
}

const TemplateIndex& PoseEstimator::IndexFor(const TemplateBank& bank) {
  return CachedIndexFor(&indices_, bank, [&] {
    return std::make_unique<TemplateIndex>(MapsView(bank.ae_features.data(), bank.num_templates, bank.ae_dim, kPatchGrid),
                                           bank.patch_masks, similarity_options());
  });
}

// Input checks, the detection's mask and box, and the query crops (reference §3.2 for crop 0).
PoseEstimator::Query PoseEstimator::PrepareQuery(const cv::Mat& rgb, const Detection& detection,
                                                 const TemplateBank& bank, EstimateReport* report) {
  GP_CHECK(!rgb.empty()) << "the query image is empty";
  GP_CHECK(rgb.type() == CV_8UC3) << "the query image must be 8-bit RGB (CV_8UC3), got " << rgb.channels()
                                  << " channels of depth " << rgb.depth();
  GP_CHECK(bank.features_id == backend_->Id())
      << "the template bank of '" << bank.object_name << "' was made with features '" << bank.features_id
      << "' but this estimator uses '" << backend_->Id() << "': re-run `gigapose onboard` with these weights";
  GP_CHECK(bank.ae_dim == backend_->AeDim() && bank.ist_dim == backend_->IstDim())
      << "template bank feature sizes (" << bank.ae_dim << ", " << bank.ist_dim << ") do not match the networks ("
      << backend_->AeDim() << ", " << backend_->IstDim() << ")";
  Query query;
  cv::Mat& mask = query.image_mask;
  if (!detection.mask.empty()) {
    GP_CHECK(detection.mask.size() == rgb.size()) << "mask size " << detection.mask.cols << "x" << detection.mask.rows
                                                  << " differs from the image size " << rgb.cols << "x" << rgb.rows;
    GP_CHECK(detection.mask.channels() == 1) << "the mask must have one channel, got " << detection.mask.channels();
    mask = detection.mask != 0;
    GP_CHECK(cv::countNonZero(mask) > 0) << "the detection mask is empty (all zero)";
  }
  BoxXyxy& box = query.box;
  if (detection.box_xywh) {
    const cv::Rect2d& b = *detection.box_xywh;
    GP_CHECK(b.width > 0 && b.height > 0) << "detection box must have a positive size, got " << b.width << "x"
                                          << b.height;
    box = BoxFromXywh(b.x, b.y, b.width, b.height);
    GP_CHECK(box.x2 > 0 && box.y2 > 0 && box.x1 < rgb.cols && box.y1 < rgb.rows)
        << "detection box [" << b.x << ", " << b.y << ", " << b.width << ", " << b.height
        << "] (xywh) lies outside the " << rgb.cols << "x" << rgb.rows << " image";
    GP_CHECK(!box.empty()) << "detection box [" << b.x << ", " << b.y << ", " << b.width << ", " << b.height
                           << "] is empty after rounding to pixels";
  } else {
    GP_CHECK(!mask.empty()) << "a detection needs a mask or a box";
    box = TightBox(mask);
  }
  if (mask.empty()) {
    mask = cv::Mat::zeros(rgb.size(), CV_8U);
    const cv::Rect inside = cv::Rect(box.x1, box.y1, box.width(), box.height()) & cv::Rect(0, 0, rgb.cols, rgb.rows);
    mask(inside).setTo(255);
  }
  // Crop 0: rgb * mask, crop box, nearest resize, letterbox, M_Q (PrepareCrop without its network input; the
  // masked image is kept for the rotated crops).
  query.masked_rgba = MaskedRgba(rgb, mask);
  const CropTransform transform = ComputeCropResizePad(box, kCropSize);
  CropInput crop = CropInputFromRgba(ApplyCropResizePad(query.masked_rgba, transform));
  const Eigen::Matrix3d detection_crop_from_image = transform.crop_from_image;
  crop.crop_from_image = detection_crop_from_image;
  crop.reference_crop = transform;
  query.crops.push_back(crop);
  query.angles_deg.push_back(0.0);
  query.crop_from_image.push_back(detection_crop_from_image);
  query.detection_crop_from_crop.push_back(Eigen::Matrix3d::Identity());
  query.patch_masks.push_back(PatchMaskFromImageMask(crop.mask.ptr<uint8_t>(), crop.mask.rows, crop.mask.cols, kPatchGrid));
  if (angle_search() > 0) {
    bool chose_crop0 = false;
    for (double angle : SearchInplaneAngles(&query, bank)) {
      report->angle_search_deg.push_back(angle * 180.0 / M_PI);
      const bool crop0 = std::abs(std::remainder(angle, 2.0 * M_PI)) < 1e-9;
      if (!crop0) AddRotatedCrop(angle, &query);
      chose_crop0 |= crop0;
    }
    query.skip_crop0 = !options_.angle_search_keep_crop0 && !chose_crop0;
  } else {
    const int n = query_rotations();
    for (int k = 1; k < n; ++k) AddRotatedCrop(2.0 * M_PI * k / n, &query);
  }
  const int n = static_cast<int>(query.crops.size());
  report->query_box = box;
  report->query_crop_from_image = detection_crop_from_image;
  crop.rgb.convertTo(report->query_crop_rgb, CV_8UC3, 255.0);
  report->query_crop_mask = crop.mask;
  report->query_patch_mask = query.patch_masks[0];
  report->query_rotations = n;
  return query;
}

void PoseEstimator::AddRotatedCrop(double angle, Query* query) {
  Eigen::Matrix3d crop_from_image;
  query->crops.push_back(InplaneRotatedCrop(query->masked_rgba, query->image_mask, query->box, angle, kCropSize,
                                          &crop_from_image));
  CropInput& crop = query->crops.back();
  crop.crop_from_image = crop_from_image;
  double degrees = std::fmod(angle * 180.0 / M_PI, 360.0);
  if (degrees < 0) degrees += 360.0;
  query->angles_deg.push_back(degrees);
  query->crop_from_image.push_back(crop_from_image);
  query->detection_crop_from_crop.push_back(query->crop_from_image[0] * crop_from_image.inverse());
  query->patch_masks.push_back(PatchMaskFromImageMask(crop.mask.ptr<uint8_t>(), crop.mask.rows, crop.mask.cols, kPatchGrid));
}

const TemplateIndex& PoseEstimator::AngleSearchIndexFor(const TemplateBank& bank) {
  return CachedIndexFor(&angle_search_indices_, bank, [&] {
    const int grid = options_.angle_search_grid, angles = angle_search();
    const std::vector<int> views = FarthestViews(bank.poses, options_.angle_search_views);
    const int num_views = static_cast<int>(views.size());
    // Entry k * num_views + v: view v rotated by k * 360 / angles degrees (k = 0 is the stored crop itself).
    std::vector<CropInput> crops(static_cast<size_t>(angles) * num_views);
    for (int v = 0; v < num_views; ++v) {
      const cv::Mat rgb8 = bank.CropRgb(views[v]);
      GP_CHECK(!rgb8.empty()) << "angle_search needs the template crops of the bank of '" << bank.object_name
                              << "' (onboard with keep_crop_png)";
      const cv::Mat mask(kCropSize, kCropSize, CV_8U, const_cast<uint8_t*>(bank.Mask(views[v])));
      GP_CHECK(cv::countNonZero(mask) > 0) << "template " << views[v] << " of '" << bank.object_name
                                           << "' has an empty mask";
      std::vector<CropInput> copies = InplaneRotatedCopies(rgb8, mask, angles);
      for (int k = 0; k < angles; ++k) crops[static_cast<size_t>(k) * num_views + v] = std::move(copies[k]);
    }
    std::vector<uint8_t> masks;
    for (const CropInput& crop : crops) {
      const std::vector<uint8_t> cells = PatchMaskFromImageMask(crop.mask.ptr<uint8_t>(), kCropSize, kCropSize, grid);
      masks.insert(masks.end(), cells.begin(), cells.end());
    }
    // Encoded in chunks, for the progress bar (the first detection of a bank loaded from a file builds it too).
    const int entries = static_cast<int>(crops.size());
    ProgressBar bar("angle-search index of '" + bank.object_name + "'", entries, options_.onboarding.show_progress);
    std::vector<float> features;
    constexpr int kChunk = 64;
    for (int first = 0; first < entries; first += kChunk) {
      const int count = std::min(kChunk, entries - first);
      const std::vector<CropInput> chunk(crops.begin() + first, crops.begin() + first + count);
      const std::vector<float> encoded = backend_->AeFeaturesOnGrid(chunk, grid);
      features.insert(features.end(), encoded.begin(), encoded.end());
      bar.Tick(count);
    }
    bar.Finish();
    LocalSimilarityOptions similarity = CoarseGridSimilarity(similarity_options(), grid);
    if (options_.angle_search_scoring == "cell") similarity.bf16 = false;  // CellAlignedScores reads float32
    return std::make_unique<TemplateIndex>(MapsView(features.data(), entries, bank.ae_dim, grid), masks, similarity);
  });
}

std::vector<double> PoseEstimator::SearchInplaneAngles(Query* query, const TemplateBank& bank) {
  const TemplateIndex& index = AngleSearchIndexFor(bank);
  const int grid = options_.angle_search_grid;
  std::vector<float> scores;
  const auto search = [&] {
    const std::vector<float> features = backend_->AeFeaturesOnGrid({query->crops[0]}, grid);
    const std::vector<uint8_t> mask =
        PatchMaskFromImageMask(query->crops[0].mask.ptr<uint8_t>(), kCropSize, kCropSize, grid);
    const FeatureMapsView view = MapsView(features.data(), 1, bank.ae_dim, grid);
    scores = options_.angle_search_scoring == "cell" ? CellAlignedScores(index, view, mask)
                                                     : index.Search(view, mask).template_scores;
  };
  // Crop 0's F_ae beside the search, when the backend runs two tasks at once and crop 0 is searched whatever the
  // angle.
  if (options_.angle_search_keep_crop0 && backend_->ConcurrentTasks() > 1) {
    EncodeCrops(query, /*with_ist=*/true, search);
  } else {
    search();
  }
  return AngleSearchCropAngles(scores, angle_search(), options_.angle_search_crops);
}

void PoseEstimator::EncodeCrops(Query* query, bool with_ist, const std::function<void()>& beside) {
  const int n = static_cast<int>(query->crops.size());
  if (query->encoded == 0 && query->skip_crop0) {
    query->ae.assign(static_cast<size_t>(backend_->AeDim()) * kPatchCount, 0.f);
    query->encoded = 1;
  }
  std::vector<std::function<void()>> tasks;
  if (beside) tasks.push_back(beside);
  const std::vector<CropInput> added(query->crops.begin() + query->encoded, query->crops.end());
  std::vector<float> ae;
  if (!added.empty()) tasks.push_back([&] { ae = backend_->AeFeatures(added); });
  std::vector<int> missing;
  for (int k = query->skip_crop0 ? 1 : 0; with_ist && k < n; ++k) {
    if (!query->ist.count(k)) missing.push_back(k);
  }
  // The other tasks read query->crops only, so this one may fill query->ist.
  if (!missing.empty()) tasks.push_back([&] { EncodeIst(query, missing); });
  backend_->RunConcurrently(tasks);
  query->ae.insert(query->ae.end(), ae.begin(), ae.end());
  query->encoded = n;
}

void PoseEstimator::EncodeIst(Query* query, const std::vector<int>& crops) {
  if (crops.empty()) return;
  std::vector<CropInput> inputs;
  for (int k : crops) inputs.push_back(query->crops[k]);
  const std::vector<float> ist = backend_->IstFeatures(inputs);
  const size_t stride = static_cast<size_t>(backend_->IstDim()) * kPatchCount;
  for (size_t i = 0; i < crops.size(); ++i) {
    query->ist[crops[i]].assign(ist.begin() + i * stride, ist.begin() + (i + 1) * stride);
  }
}

// F_ae of every query crop, the patch-level search (reference §6) of each, merged: each template keeps its
// best score over the crops (the first crop on ties), the top-K by that score (ties: lower template id) carry
// the correspondences of their best crop. One crop = the reference's retrieval.
PoseEstimator::Retrieval PoseEstimator::Retrieve(Query* query, const TemplateBank& bank, EstimateReport* report) {
  // F_ae (and, with a backend that runs tasks side by side, F_ist beside it) and the search of the crops no
  // earlier pass searched.
  const size_t done = query->searches.size();
  const size_t ae_stride = static_cast<size_t>(bank.ae_dim) * kPatchCount;
  if (done < query->crops.size()) {
    Timer timer;
    EncodeCrops(query, /*with_ist=*/backend_->ConcurrentTasks() > 1);
    report->timings.ae_ms += timer.ElapsedMs();
    timer.Restart();
    // A skipped crop 0 keeps its place in searches (no scores), so that they stay indexed by crop.
    const size_t first = done == 0 && query->skip_crop0 ? 1 : done;
    if (first > done) query->searches.emplace_back();
    const int count = static_cast<int>(query->crops.size() - first);
    const FeatureMapsView view = MapsView(query->ae.data() + first * ae_stride, count, bank.ae_dim, kPatchGrid);
    const std::vector<std::vector<uint8_t>> masks(query->patch_masks.begin() + first, query->patch_masks.end());
    for (LocalSimilarityReport& search : IndexFor(bank).SearchBatch(view, masks)) {
      query->searches.push_back(std::move(search));
    }
    report->timings.retrieval_ms += timer.ElapsedMs();
  }
  Timer timer;
  Retrieval out;
  const std::vector<LocalSimilarityReport>& searches = query->searches;
  const int num_templates = bank.num_templates;
  std::vector<float> best(num_templates, -1.f);
  std::vector<int> best_crop(num_templates, query->skip_crop0 ? 1 : 0);
  for (size_t k = 0; k < searches.size(); ++k) {
    if (searches[k].template_scores.empty()) continue;  // a skipped crop 0
    for (int n = 0; n < num_templates; ++n) {
      if (searches[k].template_scores[n] > best[n]) best[n] = searches[k].template_scores[n], best_crop[n] = k;
    }
  }
  std::vector<int> order(num_templates);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return best[a] > best[b]; });
  const int k = std::min(options_.similarity.k, num_templates);
  for (int r = 0; r < k; ++r) {
    const int n = order[r];
    // A template among the merged top-K is among the top-K of its best crop (every template above it there
    // is above it in the merged order too).
    const std::vector<RetrievalCandidate>& in_crop = searches[best_crop[n]].candidates;
    auto it = std::find_if(in_crop.begin(), in_crop.end(), [&](const RetrievalCandidate& c) { return c.template_id == n; });
    GP_CHECK(it != in_crop.end()) << "internal: template " << n << " missing from the top-K of its best crop";
    out.candidates.push_back(*it);
    out.crop_of.push_back(best_crop[n]);
  }
  report->timings.retrieval_ms += timer.ElapsedMs();
  if (!query->skip_crop0) report->query_ae_features.assign(query->ae.begin(), query->ae.begin() + ae_stride);
  return out;
}

// F_ist of the query crops the candidates use, and the heads for every correspondence (reference §7).
std::vector<CoarseCandidate> PoseEstimator::RegressCandidates(Query* query, const Retrieval& retrieval,
                                                              const CameraIntrinsics& camera,
                                                              const TemplateBank& bank) {
  // F_ist of the crops the candidates use that no earlier pass encoded.
  std::vector<int> missing;
  for (int k : retrieval.crop_of) {
    if (!query->ist.count(k) && std::find(missing.begin(), missing.end(), k) == missing.end()) missing.push_back(k);
  }
  EncodeIst(query, missing);
  std::vector<CoarseCandidate> candidates(retrieval.candidates.size());
  std::vector<RegressionJob> jobs;
  for (size_t i = 0; i < retrieval.candidates.size(); ++i) {
    const RetrievalCandidate& candidate = retrieval.candidates[i];
    const int crop = retrieval.crop_of[i];
    CoarseCandidate& coarse = candidates[i];
    coarse.template_id = candidate.template_id;
    if (crop != 0) coarse.detection_crop_from_candidate_crop = query->detection_crop_from_crop[crop];
    // A candidate of an earlier pass (the same crop and template: the same search, so the same matches) keeps its
    // predictions.
    auto done = query->regressed.find({crop, candidate.template_id});
    if (done != query->regressed.end()) {
      coarse.matches = done->second;
      continue;
    }
    coarse.matches = candidate.matches;
    if (coarse.matches.empty()) continue;
    RegressionJob job;
    job.query_ist = query->ist.at(crop).data();
    job.template_ist = bank.IstFeatures(candidate.template_id);
    job.matches = &coarse.matches;
    job.context.template_camera = bank.template_camera;
    job.context.query_camera = camera;
    job.context.template_cam_from_obj = bank.poses[candidate.template_id];
    job.context.template_crop_from_image = bank.crop_from_image[candidate.template_id];
    job.context.query_crop_from_image = query->crop_from_image[crop];
    jobs.push_back(job);
  }
  // The heads for every new candidate in one pass.
  if (!jobs.empty()) backend_->RegressBatch(jobs);
  for (size_t i = 0; i < retrieval.candidates.size(); ++i) {
    query->regressed.emplace(std::make_pair(retrieval.crop_of[i], retrieval.candidates[i].template_id),
                             candidates[i].matches);
  }
  return candidates;
}

void PoseEstimator::EstimateFromQuery(Query* query_in_out, const CameraIntrinsics& camera, const TemplateBank& bank,
                                      EstimateReport* report) {
  report->hypotheses.clear();
  const Retrieval retrieval = Retrieve(query_in_out, bank, report);
  Timer timer;
  const std::vector<CoarseCandidate> candidates = RegressCandidates(query_in_out, retrieval, camera, bank);
  const Query& query = *query_in_out;
  report->timings.ist_ms += timer.ElapsedMs();

  // --- RANSAC + pose recovery (reference §7, §8).
  timer.Restart();
  TemplateSetGeometry geometry;
  geometry.cam_from_obj = bank.poses;
  geometry.crop_from_image = bank.crop_from_image;
  geometry.K = bank.template_camera.K();
  if (options_.coarse.method == CoarsePoseMethod::kPnp) {
    geometry.depth.resize(bank.num_templates);
    for (const RetrievalCandidate& candidate : retrieval.candidates) {
      geometry.depth[candidate.template_id] = SparseTemplateDepth(bank, candidate.template_id);
    }
  }
  const CoarsePoseReport coarse = EstimateCoarsePose(candidates, geometry, report->query_crop_from_image, camera.K(),
                                                     coarse_options());
  report->timings.ransac_ms += timer.ElapsedMs();

  for (const CoarsePoseHypothesis& h : coarse.hypotheses) {
    const RetrievalCandidate& rc = retrieval.candidates[h.retrieval_rank];
    const int crop = retrieval.crop_of[h.retrieval_rank];
    PoseHypothesis out;
    out.cam_from_obj = h.cam_from_obj;
    out.score = h.score;
    out.template_id = h.template_id;
    out.retrieval_rank = h.retrieval_rank;
    out.retrieval_score = rc.score;
    out.num_correspondences = rc.num_kept();
    out.num_inliers = h.num_inliers;
    out.ransac_failed = h.failed;
    out.query_crop_from_template_crop = h.query_crop_from_template_crop;
    out.query_rotation_deg = query.angles_deg[crop];
    out.detection_crop_from_query_crop = query.detection_crop_from_crop[crop];
    out.matches = candidates[h.retrieval_rank].matches;
    out.inliers.assign(out.matches.size(), 0);
    for (int i : h.ransac.inliers) out.inliers[i] = 1;
    if (h.ransac.best_hypothesis >= 0) out.inliers[h.ransac.best_hypothesis] = 1;
    report->hypotheses.push_back(std::move(out));
  }
}

EstimateReport PoseEstimator::Estimate(const cv::Mat& rgb, const Detection& detection, const CameraIntrinsics& camera,
                                       const TemplateBank& bank) {
  Timer total;
  EstimateReport report;
  camera.Check();
  Timer timer;
  Query query = PrepareQuery(rgb, detection, bank, &report);
  report.timings.preprocess_ms = timer.ElapsedMs();
  EstimateFromQuery(&query, camera, bank, &report);
  const int canonical = canonical_crops();
  if (canonical > 0 && !report.hypotheses.empty()) {
    // M = query_crop_from_template_crop (template crop -> the detection's crop 0, whichever crop the hypothesis
    // came from) rotates the template by its angle; a crop rotated back by that angle shows the object as its
    // template does. One crop per hypothesis, best first, skipping angles within kCanonicalSeparationDeg of one
    // already added. A first-pass crop at nearly the same angle does not replace it: the canonical crop is the
    // better one (measured: docs/MODEL.md "Against issue 12's bar"), unless canonical_reuse_deg > 0: then an angle
    // within that of its hypothesis's own first-pass crop adds no crop (measured faster and worse: "Session 13").
    const auto within = [](double a, double b, double deg) {
      return std::abs(std::remainder(a - b, 2.0 * M_PI)) < deg * M_PI / 180.0;
    };
    std::vector<double> angles, added;
    for (const PoseHypothesis& h : report.hypotheses) {
      if (static_cast<int>(angles.size()) == canonical) break;
      const double angle = -SimilarityAngle(h.query_crop_from_template_crop);
      const auto taken = [&](double a) { return within(angle, a, kCanonicalSeparationDeg); };
      if (std::any_of(angles.begin(), angles.end(), taken)) continue;
      angles.push_back(angle);
      if (!within(angle, h.query_rotation_deg * M_PI / 180.0, options_.canonical_reuse_deg)) added.push_back(angle);
    }
    if (!added.empty()) {
      timer.Restart();
      for (double angle : added) AddRotatedCrop(angle, &query);
      report.timings.preprocess_ms += timer.ElapsedMs();
      report.query_rotations = static_cast<int>(query.crops.size());
      EstimateFromQuery(&query, camera, bank, &report);
    }
  }
  if (report.hypotheses.empty()) {
    report.failure_reason = "no template matched the query (no valid patch correspondence)";
  } else if (report.hypotheses[0].num_correspondences < options_.min_correspondences) {
    report.failure_reason = "too few valid patch correspondences (" +
                            std::to_string(report.hypotheses[0].num_correspondences) + " < " +
                            std::to_string(options_.min_correspondences) + ")";
  } else if (report.hypotheses[0].ransac_failed) {
    report.failure_reason = "RANSAC found no consistent correspondence (0 inliers)";
  } else {
    report.success = true;
  }
  report.timings.total_ms = total.ElapsedMs();
  return report;
}

}  // namespace gigapose
