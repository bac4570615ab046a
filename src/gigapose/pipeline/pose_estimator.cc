#include "gigapose/pipeline/pose_estimator.h"

#include <opencv2/imgproc.hpp>

#include "gigapose/geometry/sim2.h"
#include "gigapose/nn/preprocess.h"
#include "gigapose/pipeline/network_backend.h"
#include "gigapose/util/check.h"
#include "gigapose/util/timer.h"

namespace gigapose {
namespace {

constexpr int kGrid = 16;
constexpr int kPatches = kGrid * kGrid;

// A sparse template depth image holding, at the pixels the PnP variant reads (inv(M_T) * 14 * patch), the
// depth of the stored template patch points: the bank keeps patch_xyz instead of 162 full depth maps.
cv::Mat SparseTemplateDepth(const TemplateBank& bank, int n) {
  const CameraIntrinsics& camera = bank.template_camera;
  cv::Mat depth = cv::Mat::zeros(camera.height, camera.width, CV_32F);
  const Eigen::Matrix3d image_from_crop = InverseCropTransform(bank.crop_from_image[n]);
  for (int p = 0; p < kPatches; ++p) {
    const float* xyz = bank.patch_xyz.data() + (static_cast<size_t>(n) * kPatches + p) * 3;
    if (std::isnan(xyz[0])) continue;
    const Eigen::Vector3d point_in_cam = bank.poses[n] * Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
    const Eigen::Vector3d px = image_from_crop * Eigen::Vector3d(14.0 * (p % kGrid), 14.0 * (p / kGrid), 1.0);
    const int u = static_cast<int>(std::floor(px.x())), v = static_cast<int>(std::floor(px.y()));
    if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) continue;
    depth.at<float>(v, u) = static_cast<float>(point_in_cam.z());
  }
  return depth;
}

}  // namespace

void PoseEstimatorOptions::Check() const {
  network.Check();
  onboarding.Check();
  similarity.Check();
  coarse.Check();
  GP_CHECK(min_correspondences >= 1) << "min_correspondences must be >= 1, got " << min_correspondences;
}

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

TemplateBank PoseEstimator::Onboard(const TriangleMesh& mesh, const std::string& mesh_path,
                                    OnboardingReport* report) {
  return OnboardObject(mesh, mesh_path, *backend_, options_.onboarding, report);
}

const TemplateIndex& PoseEstimator::IndexFor(const TemplateBank& bank) {
  auto it = indices_.find(bank.ae_features.data());
  if (it != indices_.end() && it->second->num_templates() == bank.num_templates &&
      it->second->channels() == bank.ae_dim) {
    return *it->second;
  }
  FeatureMapsView view;
  view.data = bank.ae_features.data();
  view.num_maps = bank.num_templates;
  view.channels = bank.ae_dim;
  view.grid = kGrid;
  auto index = std::make_unique<TemplateIndex>(view, bank.patch_masks, options_.similarity);
  const TemplateIndex& ref = *index;
  indices_[bank.ae_features.data()] = std::move(index);
  return ref;
}

EstimateReport PoseEstimator::Estimate(const cv::Mat& rgb, const Detection& detection, const CameraIntrinsics& camera,
                                       const TemplateBank& bank) {
  Timer total;
  EstimateReport report;
  // --- Input checks.
  GP_CHECK(!rgb.empty()) << "the query image is empty";
  GP_CHECK(rgb.type() == CV_8UC3) << "the query image must be 8-bit RGB (CV_8UC3), got " << rgb.channels()
                                  << " channels of depth " << rgb.depth();
  camera.Check();
  GP_CHECK(bank.features_id == backend_->Id())
      << "the template bank of '" << bank.object_name << "' was made with features '" << bank.features_id
      << "' but this estimator uses '" << backend_->Id() << "': re-run `gigapose onboard` with these weights";
  GP_CHECK(bank.ae_dim == backend_->AeDim() && bank.ist_dim == backend_->IstDim())
      << "template bank feature sizes (" << bank.ae_dim << ", " << bank.ist_dim << ") do not match the networks ("
      << backend_->AeDim() << ", " << backend_->IstDim() << ")";
  cv::Mat mask;
  if (!detection.mask.empty()) {
    GP_CHECK(detection.mask.size() == rgb.size()) << "mask size " << detection.mask.cols << "x" << detection.mask.rows
                                                  << " differs from the image size " << rgb.cols << "x" << rgb.rows;
    GP_CHECK(detection.mask.channels() == 1) << "the mask must have one channel, got " << detection.mask.channels();
    mask = detection.mask != 0;
    GP_CHECK(cv::countNonZero(mask) > 0) << "the detection mask is empty (all zero)";
  }
  BoxXyxy box;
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
  if (backend_->NeedsXyz()) {
    GP_CHECK(detection.xyz.type() == CV_32FC3 && detection.xyz.size() == rgb.size() && detection.cam_from_obj)
        << "the '" << backend_->Id() << "' backend needs the detection's object-coordinate map (CV_32FC3) and pose";
  }

  // --- Query crop (reference §3.2): rgb * mask, crop box, nearest resize, letterbox, M_Q.
  Timer timer;
  const PreparedCrop prepared = PrepareCrop(rgb, mask, box, TemplateBank::kCropSize);
  report.query_box = box;
  report.query_crop_from_image = prepared.transform.crop_from_image;
  CropInput query;
  cv::Mat channels[4];
  cv::split(prepared.rgba, channels);
  cv::merge(channels, 3, query.rgb);
  prepared.mask.convertTo(query.mask, CV_8U);
  if (backend_->NeedsXyz()) query.xyz = ApplyCropResizePad(detection.xyz, prepared.transform);
  query.cam_from_obj = detection.cam_from_obj;
  query.rgb.convertTo(report.query_crop_rgb, CV_8UC3, 255.0);
  report.timings.preprocess_ms = timer.ElapsedMs();

  // --- F_ae + retrieval (reference §6).
  timer.Restart();
  const std::vector<float> query_ae = backend_->AeFeatures({query});
  report.timings.ae_ms = timer.ElapsedMs();
  timer.Restart();
  const TemplateIndex& index = IndexFor(bank);
  const std::vector<uint8_t> query_patch_mask =
      PatchMaskFromImageMask(query.mask.ptr<uint8_t>(), query.mask.rows, query.mask.cols, kGrid);
  FeatureMapsView query_view;
  query_view.data = query_ae.data();
  query_view.num_maps = 1;
  query_view.channels = bank.ae_dim;
  query_view.grid = kGrid;
  const LocalSimilarityReport retrieval = index.Search(query_view, query_patch_mask);
  report.timings.retrieval_ms = timer.ElapsedMs();
  report.query_ae_features = query_ae;
  report.query_patch_mask = query_patch_mask;
  report.query_crop_mask = query.mask;

  // --- F_ist + heads for every correspondence of every candidate (reference §7).
  timer.Restart();
  const std::vector<float> query_ist = backend_->IstFeatures({query});
  std::vector<CoarseCandidate> candidates;
  RegressionContext context;
  context.template_camera = bank.template_camera;
  context.query_crop_from_image = report.query_crop_from_image;
  context.query_camera = camera;
  context.query_cam_from_obj = detection.cam_from_obj;
  for (const RetrievalCandidate& candidate : retrieval.candidates) {
    std::vector<PatchCorrespondence> pairs;
    std::vector<int> slots;
    for (int t = 0; t < kPatches; ++t) {
      if (candidate.template_pts[2 * t] < 0) continue;
      pairs.push_back({candidate.query_pts[2 * t], candidate.query_pts[2 * t + 1], candidate.template_pts[2 * t],
                       candidate.template_pts[2 * t + 1]});
      slots.push_back(t);
    }
    context.template_cam_from_obj = bank.poses[candidate.template_id];
    context.template_crop_from_image = bank.crop_from_image[candidate.template_id];
    std::vector<float> rel_scale(kPatches, -1000.f), rel_inplane(2 * kPatches, -1000.f);
    if (!pairs.empty()) {
      const std::vector<PairPrediction> predictions =
          backend_->Regress(query_ist.data(), bank.IstFeatures(candidate.template_id), pairs, context);
      for (size_t i = 0; i < slots.size(); ++i) {
        rel_scale[slots[i]] = predictions[i].scale;
        rel_inplane[2 * slots[i]] = predictions[i].cos;
        rel_inplane[2 * slots[i] + 1] = predictions[i].sin;
      }
    }
    CoarseCandidate coarse = MakeCoarseCandidate(candidate, rel_scale, rel_inplane);
    candidates.push_back(std::move(coarse));
  }
  report.timings.ist_ms = timer.ElapsedMs();

  // --- RANSAC + pose recovery (reference §7, §8).
  timer.Restart();
  TemplateSetGeometry geometry;
  geometry.cam_from_obj = bank.poses;
  geometry.crop_from_image = bank.crop_from_image;
  geometry.K = bank.template_camera.K();
  if (options_.coarse.ransac.method == CorrespondenceMethod::kPnp) {
    geometry.depth.resize(bank.num_templates);
    for (const RetrievalCandidate& candidate : retrieval.candidates) {
      geometry.depth[candidate.template_id] = SparseTemplateDepth(bank, candidate.template_id);
    }
  }
  const CoarsePoseReport coarse = EstimateCoarsePose(candidates, geometry, report.query_crop_from_image, camera.K(),
                                                     options_.coarse);
  report.timings.ransac_ms = timer.ElapsedMs();

  for (const CoarsePoseHypothesis& h : coarse.hypotheses) {
    PoseHypothesis out;
    out.cam_from_obj = h.cam_from_obj;
    out.score = h.score;
    out.template_id = h.template_id;
    out.retrieval_rank = h.retrieval_rank;
    out.retrieval_score = retrieval.candidates[h.retrieval_rank].score;
    out.num_correspondences = retrieval.candidates[h.retrieval_rank].num_kept;
    out.num_inliers = h.num_inliers;
    out.ransac_failed = h.failed;
    out.query_crop_from_template_crop = h.ransac.query_crop_from_template_crop;
    const RetrievalCandidate& rc = retrieval.candidates[h.retrieval_rank];
    std::vector<uint8_t> is_inlier(kPatches, 0);
    for (int slot : h.ransac.inlier_slots) is_inlier[slot] = 1;
    if (h.ransac.best_hypothesis >= 0) is_inlier[h.ransac.best_hypothesis] = 1;
    for (int t = 0; t < kPatches; ++t) {
      if (rc.template_pts[2 * t] < 0) continue;
      out.correspondences.emplace_back(rc.query_pts[2 * t], rc.query_pts[2 * t + 1], rc.template_pts[2 * t],
                                       rc.template_pts[2 * t + 1]);
      out.inliers.push_back(is_inlier[t]);
    }
    report.hypotheses.push_back(std::move(out));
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
