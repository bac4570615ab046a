#include "gigapose/pipeline/pose_refiner.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/geometry/crop.h"
#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/sim2.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/nn/preprocess.h"
#include "gigapose/util/check.h"
#include "gigapose/util/timer.h"

namespace gigapose {
namespace {


// A rendered patch that a query patch can be matched to: its position in the (unshifted) query crop frame,
// its object point and its feature column.
struct RenderedPatch {
  Eigen::Vector2d crop_position;
  Eigen::Vector3d object_point;
  int crop = 0;   // which shifted crop
  int patch = 0;  // row * 16 + col in that crop
};

cv::Mat AffineOf(const Eigen::Matrix3d& m) {
  return (cv::Mat_<double>(2, 3) << m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2));
}

}  // namespace

void VerificationOptions::Check() const {
  GP_CHECK(mask_weight >= 0 && feature_weight >= 0 && inlier_weight >= 0 &&
           mask_weight + feature_weight + inlier_weight > 0)
      << "VerificationOptions: weights must be >= 0 and not all 0, got " << mask_weight << ", " << feature_weight
      << ", " << inlier_weight;
}

void DepthOptions::Check() const {
  GP_CHECK(icp_iterations >= 0) << "DepthOptions.icp_iterations must be >= 0, got " << icp_iterations;
  GP_CHECK(icp_max_distance > 0 && tolerance > 0)
      << "DepthOptions: icp_max_distance " << icp_max_distance << " and tolerance " << tolerance << " must be > 0";
}

void RefinementOptions::Check() const {
  GP_CHECK(iterations >= 0) << "RefinementOptions.iterations must be >= 0, got " << iterations;
  GP_CHECK(hypotheses >= 1) << "RefinementOptions.hypotheses must be >= 1, got " << hypotheses;
  GP_CHECK(subdivisions >= 1 && subdivisions <= 7)
      << "RefinementOptions.subdivisions must be in [1, 7], got " << subdivisions;
  GP_CHECK(search_radius >= 0 && search_radius < kPatchGrid)
      << "RefinementOptions.search_radius must be in [0, 15] patches, got " << search_radius;
  GP_CHECK(min_similarity >= -1 && min_similarity <= 1)
      << "RefinementOptions.min_similarity must be in [-1, 1], got " << min_similarity;
  GP_CHECK(inlier_threshold_px > 0) << "RefinementOptions.inlier_threshold_px must be > 0, got "
                                     << inlier_threshold_px;
  GP_CHECK(min_inliers >= 4) << "RefinementOptions.min_inliers must be >= 4 (PnP), got " << min_inliers;
  GP_CHECK(temperature > 0) << "RefinementOptions.temperature must be > 0, got " << temperature;
  GP_CHECK(converged_mm >= 0) << "RefinementOptions.converged_mm must be >= 0, got " << converged_mm;
  GP_CHECK(crops_per_pass >= 1) << "RefinementOptions.crops_per_pass must be >= 1, got " << crops_per_pass;
  verification.Check();
  depth.Check();
}

// The render of one pose cropped at the sub-patch offsets: features and located patches.
struct PoseRefiner::RenderedCrops {
  bool visible = false;
  std::vector<RenderedPatch> patches;  // every rendered patch with a surface point, in crop order
  std::vector<float> patch_features;   // [patches][D], their F_ae features
};

// One render of the mesh at a pose in the query camera, with what the crops are cut from.
struct PoseRefiner::PoseRender {
  Rigid3d pose;                // cam_from_obj, mm
  CameraIntrinsics camera;
  RenderResult render;         // H x W: rgb, xyz (object mm), instance ids
  cv::Mat foreground;          // H x W CV_8U 0/255, the silhouette
  cv::Mat rgb;                 // H x W CV_32FC3 in [0, 1], black off the silhouette
  bool visible = false;        // any foreground pixel
  Eigen::Matrix3d centre_crop_from_image = Eigen::Matrix3d::Zero();  // the M_Q of centre_features
  std::vector<float> centre_features;  // [D][16][16] F_ae of the crop with M_Q itself (empty until computed)
};

// 2D (query image) - 3D (object) matches of the query patches.
struct PoseRefiner::Matches {
  std::vector<cv::Point3f> object_points;
  std::vector<cv::Point2f> image_points;
};

PoseRefiner::PoseRefiner(const TriangleMesh& mesh, FeatureBackend& backend, const RefinementOptions& options)
    : backend_(backend), options_(options) {
  options_.Check();
  diameter_mm_ = MeshDiameter(mesh.vertices);
  GP_CHECK(diameter_mm_ > 0) << "PoseRefiner: the mesh has no extent (diameter 0)";
  RendererOptions render;
  render.lighting = Lighting::kFlat;  // as the templates the features were trained to match
  renderer_ = Renderer::Create(render);
  renderer_->AddMesh(0, mesh);
}

PoseRefiner::~PoseRefiner() = default;

namespace {

void CheckCoarse(const EstimateReport& coarse, int dim, const CameraIntrinsics& camera) {
  camera.Check();
  GP_CHECK(camera.width > 0 && camera.height > 0) << "PoseRefiner: the camera needs the image size";
  const size_t features = coarse.query_ae_features.size();
  GP_CHECK((features == 0 || features == static_cast<size_t>(dim) * kPatchCount) &&
           coarse.query_patch_mask.size() == static_cast<size_t>(kPatchCount))
      << "PoseRefiner: the coarse report holds no query features of dimension " << dim
      << " (was it made by an estimator with this backend?)";
  GP_CHECK(coarse.query_crop_mask.type() == CV_8U && coarse.query_crop_mask.rows == kCropSize &&
           coarse.query_crop_mask.cols == kCropSize)
      << "PoseRefiner: the coarse report holds no 224x224 query crop mask";
  GP_CHECK(!coarse.query_ae_features.empty() || (coarse.query_crop_rgb.type() == CV_8UC3 &&
                                                 coarse.query_crop_rgb.size() == coarse.query_crop_mask.size()))
      << "PoseRefiner: the coarse report holds neither query features nor a 224x224 query crop";
}

// The render cropped with `crop_from_image` (image pixels -> 224^2 crop pixels): RGB (bilinear, black off the
// object), mask 0/1 and object coordinates (mm, nearest). Writes into crop's buffers (reused when allocated).
void CropRender(const cv::Mat& rgb, const cv::Mat& foreground, const cv::Mat& xyz, const Eigen::Matrix3d& crop_from_image,
                const Rigid3d& pose, CropInput* crop) {
  const cv::Mat affine = AffineOf(crop_from_image);
  const cv::Size size(kCropSize, kCropSize);
  cv::warpAffine(rgb, crop->rgb, affine, size, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::warpAffine(foreground, crop->mask, affine, size, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
  crop->mask = crop->mask / 255;  // 0/255 -> 0/1 (in place)
  cv::warpAffine(xyz, crop->xyz, affine, size, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
  crop->rgb.setTo(cv::Scalar::all(0), crop->mask == 0);
  crop->crop_from_image = crop_from_image;
  crop->cam_from_obj = pose;
}

bool SameCamera(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.fx == b.fx && a.fy == b.fy && a.cx == b.cx && a.cy == b.cy && a.width == b.width && a.height == b.height;
}

}  // namespace

PoseRefiner::PoseRender& PoseRefiner::RenderAt(const Rigid3d& pose, const CameraIntrinsics& camera) {
  if (last_render_ && last_render_->pose.rotation == pose.rotation && last_render_->pose.translation == pose.translation &&
      SameCamera(last_render_->camera, camera)) {
    return *last_render_;  // the renderer is deterministic: the same pose and camera give the same images
  }
  if (!last_render_) last_render_ = std::make_unique<PoseRender>();
  PoseRender& r = *last_render_;
  r.pose = pose;
  r.camera = camera;
  RenderRequest request;
  request.xyz = true;              // where each rendered patch is on the object (and what the oracle backend reads)
  request.instance_masks = false;  // one instance: its mask is the foreground
  r.render = renderer_->Render({{0, pose}}, camera, request);
  r.foreground = r.render.ForegroundMask();
  r.visible = cv::countNonZero(r.foreground) > 0;
  r.render.rgb.convertTo(r.rgb, CV_32FC3, 1.0 / 255.0);
  r.rgb.setTo(cv::Scalar::all(0), r.foreground == 0);
  r.centre_features.clear();
  return r;
}

const std::vector<float>& PoseRefiner::CentreFeatures(PoseRender& render, const Eigen::Matrix3d& crop_from_image,
                                                      const CropInput& crop) {
  if (render.centre_features.empty() || render.centre_crop_from_image != crop_from_image) {
    render.centre_features = backend_.AeFeatures({crop});
    render.centre_crop_from_image = crop_from_image;
  }
  return render.centre_features;
}

const std::vector<float>& PoseRefiner::QueryFeatures(const EstimateReport& coarse) {
  if (!coarse.query_ae_features.empty()) return coarse.query_ae_features;
  // Crop 0 as the estimator made it: its [0, 1] floats were 8-bit / 255 (MaskedRgba's division), so the 8-bit
  // copy in the report gives them back exactly, and its transforms follow from the box.
  CropInput crop = CropInputFromRgba(MaskedRgba(coarse.query_crop_rgb, coarse.query_crop_mask));
  crop.crop_from_image = coarse.query_crop_from_image;
  crop.reference_crop = ComputeCropResizePad(coarse.query_box, kCropSize);
  const bool same = !query_crop_.rgb.empty() && cv::norm(query_crop_.rgb, crop.rgb, cv::NORM_INF) == 0 &&
                    cv::norm(query_crop_.mask, crop.mask, cv::NORM_INF) == 0 &&
                    query_crop_.crop_from_image == crop.crop_from_image;
  if (same) return query_features_;
  query_features_ = backend_.AeFeatures({crop});
  query_crop_ = crop;
  return query_features_;
}

PoseRefiner::RenderedCrops PoseRefiner::RenderCrops(const EstimateReport& coarse, const CameraIntrinsics& camera,
                                                    const Rigid3d& pose, RefinementIteration* timing) {
  Timer timer;
  RenderedCrops out;
  PoseRender& render = RenderAt(pose, camera);
  timing->render_ms = timer.ElapsedMs();
  out.visible = render.visible;
  if (!out.visible) return out;
  // Crops of the render at sub-patch offsets d: crop pixel u' = M_Q x - d, so patch centre c of a shifted crop
  // lies at c + d in the query crop. They go through F_ae crops_per_pass at a time (the buffers of pass_ reused).
  const int n = options_.subdivisions, count = n * n, dim = backend_.AeDim();
  const size_t map_size = static_cast<size_t>(dim) * kPatchCount;
  for (int first = 0; first < count; first += options_.crops_per_pass) {
    timer.Restart();
    const int size = std::min(options_.crops_per_pass, count - first);
    pass_.resize(size);
    std::vector<size_t> begin(size + 1);  // crop j of the pass has out.patches[begin[j], begin[j + 1])
    int centre = -1;  // the index in pass_ of the unshifted crop (odd subdivisions), whose F_ae may be known
    for (int j = 0; j < size; ++j) {
      const int k = first + j, sx = k % n, sy = k / n;
      const Eigen::Vector2d d(kPatchSize * (sx - (n - 1) / 2.0) / n, kPatchSize * (sy - (n - 1) / 2.0) / n);
      Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
      shift(0, 2) = -d.x();
      shift(1, 2) = -d.y();
      const Eigen::Matrix3d crop_from_image = shift * coarse.query_crop_from_image;
      CropRender(render.rgb, render.foreground, render.render.xyz, crop_from_image, pose, &pass_[j]);
      if (crop_from_image == coarse.query_crop_from_image) centre = j;
      begin[j] = out.patches.size();
      for (int p = 0; p < kPatchCount; ++p) {
        RenderedPatch patch;
        if (!PatchSurfacePoint(pass_[j].mask, &pass_[j].xyz, p / kPatchGrid, p % kPatchGrid, &patch.crop_position,
                               &patch.object_point)) {
          continue;
        }
        patch.crop_position += d;
        patch.crop = k;
        patch.patch = p;
        out.patches.push_back(patch);
      }
    }
    begin[size] = out.patches.size();
    timing->crops_ms += timer.ElapsedMs();
    timer.Restart();
    std::vector<CropInput> rest;  // the crops of the pass without a known F_ae (Mat headers: no pixel copy)
    for (int j = 0; j < size; ++j) {
      if (j != centre) rest.push_back(pass_[j]);
    }
    const std::vector<float> computed = rest.empty() ? std::vector<float>() : backend_.AeFeatures(rest);
    const float* known = centre >= 0 ? CentreFeatures(render, coarse.query_crop_from_image, pass_[centre]).data() : nullptr;
    // [D][16][16] maps -> a [D] row per located patch.
    out.patch_features.resize(out.patches.size() * dim);
    for (int j = 0, r = 0; j < size; ++j) {
      const float* map = j == centre ? known : computed.data() + r++ * map_size;
      for (size_t i = begin[j]; i < begin[j + 1]; ++i) {
        float* row = out.patch_features.data() + i * dim;
        for (int c = 0; c < dim; ++c) row[c] = map[c * kPatchCount + out.patches[i].patch];
      }
    }
    timing->features_ms += timer.ElapsedMs();
  }
  return out;
}

namespace {

// (*out)[i] = the dot product of `query` with rows[i] (dim floats each): float products summed in double in channel
// order, as a plain loop does; eight rows at a time, so that their sums run side by side.
void DotProducts(const float* query, const std::vector<const float*>& rows, int dim, std::vector<double>* out) {
  constexpr int kLanes = 8;
  out->assign(rows.size(), 0.0);
  size_t i = 0;
  for (; i + kLanes <= rows.size(); i += kLanes) {
    double sum[kLanes] = {};
    const float* const* r = rows.data() + i;
    for (int c = 0; c < dim; ++c) {
      const float q = query[c];
      for (int j = 0; j < kLanes; ++j) sum[j] += q * r[j][c];
    }
    std::copy(sum, sum + kLanes, out->data() + i);
  }
  for (; i < rows.size(); ++i) {
    double sum = 0;
    for (int c = 0; c < dim; ++c) sum += query[c] * rows[i][c];
    (*out)[i] = sum;
  }
}

}  // namespace

// Each valid query patch -> the most similar rendered patches nearby -> a 2D (image) - 3D (object) match.
PoseRefiner::Matches PoseRefiner::MatchQueryPatches(const EstimateReport& coarse,
                                                    const std::vector<float>& query_features,
                                                    const RenderedCrops& crops) const {
  const int dim = backend_.AeDim();
  const double radius_px = kPatchSize * (options_.search_radius + 0.5);
  const Eigen::Matrix3d image_from_crop = InverseCropTransform(coarse.query_crop_from_image);
  // The query's [D][16][16] map -> a [D] row for patch q.
  std::vector<float> query(dim);
  std::vector<const RenderedPatch*> candidates;  // of one query patch, in crop order (the soft arg-max sums so)
  std::vector<const float*> rows;                // their feature rows
  std::vector<double> similarities;
  Matches out;
  for (int q = 0; q < kPatchCount; ++q) {
    if (!coarse.query_patch_mask[q]) continue;
    Eigen::Vector2d centre;
    Eigen::Vector3d unused;
    if (!PatchSurfacePoint(coarse.query_crop_mask, nullptr, q / kPatchGrid, q % kPatchGrid, &centre, &unused)) continue;
    for (int c = 0; c < dim; ++c) query[c] = query_features[c * kPatchCount + q];
    candidates.clear();
    rows.clear();
    for (size_t i = 0; i < crops.patches.size(); ++i) {
      if ((crops.patches[i].crop_position - centre).cwiseAbs().maxCoeff() > radius_px) continue;
      candidates.push_back(&crops.patches[i]);
      rows.push_back(crops.patch_features.data() + i * dim);
    }
    DotProducts(query.data(), rows, dim, &similarities);
    double best = -2;
    for (double similarity : similarities) best = std::max(best, similarity);
    if (candidates.empty() || best < options_.min_similarity) continue;
    // Soft arg-max: the similarity-weighted mean of the candidates' object points (weights
    // exp((s - s_best) / temperature)), which interpolates between the sub-patch positions.
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    double weight_sum = 0;
    for (size_t i = 0; i < candidates.size(); ++i) {
      const double w = std::exp((similarities[i] - best) / options_.temperature);
      if (w < 1e-3) continue;
      point += w * candidates[i]->object_point;
      weight_sum += w;
    }
    point /= weight_sum;
    const Eigen::Vector3d pixel = image_from_crop * Eigen::Vector3d(centre.x(), centre.y(), 1.0);
    out.image_points.emplace_back(static_cast<float>(pixel.x() / pixel.z()), static_cast<float>(pixel.y() / pixel.z()));
    out.object_points.emplace_back(static_cast<float>(point.x()), static_cast<float>(point.y()),
                                   static_cast<float>(point.z()));
  }
  return out;
}

// PnP from the current pose: Levenberg-Marquardt on the matches, then on those within the threshold, three rounds
// (a local refinement: no minimal-set RANSAC, whose EPnP fits can jump to a mirrored pose). False when too few
// inliers remain.
bool PoseRefiner::SolvePnp(const Matches& matches, const CameraIntrinsics& camera, const Rigid3d& pose, Rigid3d* next,
                           RefinementIteration* step) const {
  const cv::Mat K = (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  const Eigen::Vector3d axis_angle = RotationToAxisAngle(pose.rotation);  // = OpenCV's Rodrigues vector
  cv::Mat rvec = (cv::Mat_<double>(3, 1) << axis_angle.x(), axis_angle.y(), axis_angle.z());
  cv::Mat tvec = (cv::Mat_<double>(3, 1) << pose.translation.x(), pose.translation.y(), pose.translation.z());
  std::vector<cv::Point3f> active_object = matches.object_points;
  std::vector<cv::Point2f> active_image = matches.image_points;
  double error_sum = 0;
  for (int round = 0; round < 3; ++round) {
    cv::solvePnPRefineLM(active_object, active_image, K, cv::noArray(), rvec, tvec);
    std::vector<cv::Point2f> reprojected;
    cv::projectPoints(matches.object_points, rvec, tvec, K, cv::noArray(), reprojected);
    active_object.clear();
    active_image.clear();
    error_sum = 0;
    for (size_t i = 0; i < matches.object_points.size(); ++i) {
      const double error = cv::norm(reprojected[i] - matches.image_points[i]);
      if (error > options_.inlier_threshold_px) continue;
      active_object.push_back(matches.object_points[i]);
      active_image.push_back(matches.image_points[i]);
      error_sum += error;
    }
    if (static_cast<int>(active_object.size()) < options_.min_inliers) break;
  }
  step->inliers = static_cast<int>(active_object.size());
  step->mean_inlier_error_px = step->inliers > 0 ? error_sum / step->inliers : 0.0;
  if (step->inliers < options_.min_inliers || tvec.at<double>(2) <= 0) return false;
  *next = Rigid3d(AxisAngleToRotation(Eigen::Vector3d(rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2))),
                  Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
  return true;
}

RefinementReport PoseRefiner::Refine(const EstimateReport& coarse, const CameraIntrinsics& camera,
                                     const Rigid3d& initial) {
  Timer total;
  CheckCoarse(coarse, backend_.AeDim(), camera);
  const std::vector<float>& query_features = QueryFeatures(coarse);
  RefinementReport report;
  report.cam_from_obj = initial;
  for (int iteration = 0; iteration < options_.iterations; ++iteration) {
    Timer timer;
    RefinementIteration step;
    const Rigid3d pose = report.cam_from_obj;
    const RenderedCrops crops = RenderCrops(coarse, camera, pose, &step);
    if (!crops.visible) {
      report.stop_reason = "the object is outside the image at the current pose";
      break;
    }
    Timer stage;
    const Matches matches = MatchQueryPatches(coarse, query_features, crops);
    step.match_ms = stage.ElapsedMs();
    step.matches = static_cast<int>(matches.object_points.size());
    Rigid3d next;
    const bool enough = step.matches >= options_.min_inliers;
    stage.Restart();
    const bool solved = enough && SolvePnp(matches, camera, pose, &next, &step);
    step.pnp_ms = stage.ElapsedMs();
    step.ms = timer.ElapsedMs();
    if (!solved) {
      report.iterations.push_back(step);
      report.stop_reason = enough ? "too few PnP inliers (" + std::to_string(step.inliers) + " < " +
                                        std::to_string(options_.min_inliers) + ")"
                                  : "too few matches (" + std::to_string(step.matches) + " < " +
                                        std::to_string(options_.min_inliers) + ")";
      break;
    }
    // How far the object moved: translation change plus the rotation change at the object's radius.
    const double angle = Eigen::AngleAxisd(next.rotation * pose.rotation.transpose()).angle();
    const double moved = (next.translation - pose.translation).norm() + angle * diameter_mm_ / 2;
    step.accepted = true;
    report.iterations.push_back(step);
    report.cam_from_obj = next;
    report.refined = true;
    if (moved < options_.converged_mm) {
      if (iteration + 1 < options_.iterations) report.stop_reason = "converged";
      break;
    }
  }
  report.total_ms = total.ElapsedMs();
  return report;
}

Verification PoseRefiner::Verify(const EstimateReport& coarse, const cv::Mat& detection_mask,
                                 const CameraIntrinsics& camera, const Rigid3d& pose, int inliers,
                                 const cv::Mat& depth) {
  Timer timer;
  const int dim = backend_.AeDim();
  CheckCoarse(coarse, dim, camera);
  GP_CHECK(detection_mask.type() == CV_8U && detection_mask.cols == camera.width && detection_mask.rows == camera.height)
      << "PoseRefiner::Verify: the detection mask must be CV_8U of the image size " << camera.width << "x"
      << camera.height;
  Verification v;
  Timer stage;
  PoseRender& pose_render = RenderAt(pose, camera);
  const RenderResult& render = pose_render.render;
  v.render_ms = stage.ElapsedMs();
  const cv::Mat& silhouette = pose_render.foreground;
  const cv::Mat detected = detection_mask > 0;
  const int inter = cv::countNonZero(silhouette & detected), uni = cv::countNonZero(silhouette | detected);
  v.mask_iou = uni > 0 ? static_cast<double>(inter) / uni : 0.0;
  int valid = 0;
  for (uint8_t m : coarse.query_patch_mask) valid += m != 0;
  v.inlier_ratio = valid > 0 ? std::min(1.0, static_cast<double>(inliers) / valid) : 0.0;
  if (inter > 0) {
    // The render cropped as the query: the same patch grid, so patch q of both crops looks at the same place.
    CropInput crop;
    CropRender(pose_render.rgb, silhouette, render.xyz, coarse.query_crop_from_image, pose, &crop);
    stage.Restart();
    const std::vector<float>& rendered = CentreFeatures(pose_render, coarse.query_crop_from_image, crop);
    v.features_ms = stage.ElapsedMs();
    const std::vector<uint8_t> rendered_mask = PatchMaskFromImageMask(crop.mask, kPatchGrid);
    double sum = 0;
    const float* query = QueryFeatures(coarse).data();
    for (int q = 0; q < kPatchCount; ++q) {
      if (!coarse.query_patch_mask[q] || !rendered_mask[q]) continue;
      double similarity = 0;
      for (int c = 0; c < dim; ++c) similarity += query[c * kPatchCount + q] * rendered[c * kPatchCount + q];
      sum += similarity;
      ++v.rendered_patches;
    }
    v.feature_agreement = v.rendered_patches > 0 ? sum / v.rendered_patches : 0.0;
  }
  const VerificationOptions& w = options_.verification;
  double weighted = w.mask_weight * v.mask_iou + w.feature_weight * v.feature_agreement + w.inlier_weight * v.inlier_ratio;
  double weights = w.mask_weight + w.feature_weight + w.inlier_weight;
  if (!depth.empty()) {
    GP_CHECK(depth.type() == CV_32F && depth.size() == detection_mask.size())
        << "PoseRefiner::Verify: the depth image must be CV_32F (mm) of the image size";
    // Mask pixels where the query has depth: the render must be there and agree within the tolerance.
    const double tolerance = options_.depth.tolerance * diameter_mm_;
    int valid = 0, agree = 0;
    for (int y = 0; y < depth.rows; ++y) {
      const float* d = depth.ptr<float>(y);
      const float* r = render.depth.ptr<float>(y);
      const uint8_t* m = detected.ptr<uint8_t>(y);
      for (int x = 0; x < depth.cols; ++x) {
        if (!m[x] || d[x] <= 0) continue;
        ++valid;
        agree += r[x] > 0 && std::abs(r[x] - d[x]) <= tolerance;
      }
    }
    v.depth_agreement = valid > 0 ? static_cast<double>(agree) / valid : 0.0;
    weighted += w.depth_weight * v.depth_agreement;
    weights += w.depth_weight;
  }
  v.score = weighted / weights;
  v.ms = timer.ElapsedMs();
  return v;
}

Rigid3d PoseRefiner::AlignToDepth(const Rigid3d& initial, const cv::Mat& depth, const cv::Mat& mask,
                                  const CameraIntrinsics& camera, int* rounds) {
  GP_CHECK(depth.type() == CV_32F && depth.size() == mask.size())
      << "PoseRefiner::AlignToDepth: the depth image must be CV_32F (mm) of the mask size";
  Rigid3d pose = initial;
  *rounds = 0;
  const double max_distance = options_.depth.icp_max_distance * diameter_mm_;
  for (int round = 0; round < options_.depth.icp_iterations; ++round) {
    RenderRequest request;
    request.instance_masks = false;  // only the depth is used
    const RenderResult render = renderer_->Render({{0, pose}}, camera, request);
    // Pixel-wise pairs: the rendered surface point and the query's depth point on the same ray.
    std::vector<Eigen::Vector3d> source, target;
    for (int y = 0; y < depth.rows; y += 2) {
      const float* d = depth.ptr<float>(y);
      const float* r = render.depth.ptr<float>(y);
      const uint8_t* m = mask.ptr<uint8_t>(y);
      for (int x = 0; x < depth.cols; x += 2) {
        if (!m[x] || d[x] <= 0 || r[x] <= 0 || std::abs(d[x] - r[x]) > max_distance) continue;
        const Eigen::Vector3d ray((x + 0.5 - camera.cx) / camera.fx, (y + 0.5 - camera.cy) / camera.fy, 1.0);
        source.push_back(ray * r[x]);
        target.push_back(ray * d[x]);
      }
    }
    if (source.size() < 50) break;
    // Kabsch: the rigid motion (camera frame) taking the rendered points onto the depth points.
    Eigen::Vector3d cs = Eigen::Vector3d::Zero(), ct = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < source.size(); ++i) cs += source[i], ct += target[i];
    cs /= source.size();
    ct /= target.size();
    Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
    for (size_t i = 0; i < source.size(); ++i) h += (source[i] - cs) * (target[i] - ct).transpose();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d r = svd.matrixV() * svd.matrixU().transpose();
    if (r.determinant() < 0) {
      Eigen::Matrix3d v = svd.matrixV();
      v.col(2) *= -1;
      r = v * svd.matrixU().transpose();
    }
    const Eigen::Vector3d t = ct - r * cs;
    pose = Rigid3d(r * pose.rotation, r * pose.translation + t);
    ++*rounds;
    if (t.norm() + Eigen::AngleAxisd(r).angle() * diameter_mm_ / 2 < options_.converged_mm) break;
  }
  return pose;
}

MultiHypothesisReport PoseRefiner::RefineHypotheses(const EstimateReport& coarse, const cv::Mat& detection_mask,
                                                    const CameraIntrinsics& camera, const cv::Mat& depth) {
  Timer total;
  MultiHypothesisReport report;
  const int n = std::min<int>(options_.hypotheses, static_cast<int>(coarse.hypotheses.size()));
  for (int i = 0; i < n; ++i) {
    const PoseHypothesis& h = coarse.hypotheses[i];
    RefinedHypothesis r;
    r.hypothesis = i;
    r.coarse_pose = r.cam_from_obj = h.cam_from_obj;
    r.coarse_verification = r.verification =
        Verify(coarse, detection_mask, camera, h.cam_from_obj, h.num_inliers, depth);
    Rigid3d pose = h.cam_from_obj;
    int inliers = h.num_inliers;
    bool moved = false;
    if (options_.iterations > 0) {
      r.refinement = Refine(coarse, camera, h.cam_from_obj);
      if (r.refinement.refined) {
        pose = r.refinement.cam_from_obj;
        inliers = r.refinement.iterations.empty() ? 0 : r.refinement.iterations.back().inliers;
        moved = true;
      }
    }
    if (!depth.empty() && options_.depth.icp_iterations > 0) {
      pose = AlignToDepth(pose, depth, detection_mask, camera, &r.icp_iterations);
      moved = moved || r.icp_iterations > 0;
    }
    if (moved) {
      const Verification refined = Verify(coarse, detection_mask, camera, pose, inliers, depth);
      r.rejected = refined.score < r.coarse_verification.score;
      if (!r.rejected) {
        r.cam_from_obj = pose;
        r.verification = refined;
      }
    }
    if (report.best < 0 || r.verification.score > report.candidates[report.best].verification.score) {
      report.best = static_cast<int>(report.candidates.size());
    }
    report.candidates.push_back(std::move(r));
  }
  report.total_ms = total.ElapsedMs();
  return report;
}

cv::Mat RefinementMask(const Detection& detection, const cv::Size& size) {
  if (!detection.mask.empty()) return detection.mask != 0;
  cv::Mat mask = cv::Mat::zeros(size, CV_8U);
  GP_CHECK(detection.box_xywh.has_value()) << "RefinementMask: the detection has neither a mask nor a box";
  const cv::Rect2d& b = *detection.box_xywh;
  mask(cv::Rect(cv::Point(static_cast<int>(b.x), static_cast<int>(b.y)),
                cv::Point(static_cast<int>(b.x + b.width), static_cast<int>(b.y + b.height))) &
       cv::Rect(0, 0, size.width, size.height)) = 255;
  return mask;
}

TriangleMesh LoadBankMesh(const TemplateBank& bank, const std::string& path) {
  MeshLoadOptions load;
  load.units = ParseMeshUnits(bank.mesh_units);  // the units the bank was onboarded with
  return LoadMesh(path.empty() ? bank.mesh_path : path, load);
}

const RefinedHypothesis* AdoptBestRefinement(const MultiHypothesisReport& refined, EstimateReport* report) {
  const RefinedHypothesis* best = refined.Best();
  if (best && !report->hypotheses.empty()) report->hypotheses[0].cam_from_obj = best->cam_from_obj;
  return best;
}

}  // namespace gigapose
