#include "gigapose/pipeline/pose_refiner.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/sim2.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/util/check.h"
#include "gigapose/util/timer.h"

namespace gigapose {
namespace {

constexpr int kGrid = 16;
constexpr int kPatches = kGrid * kGrid;
constexpr int kPatch = 14;
constexpr int kCrop = kGrid * kPatch;  // 224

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

void RefinementOptions::Check() const {
  GP_CHECK(iterations >= 1) << "RefinementOptions.iterations must be >= 1, got " << iterations;
  GP_CHECK(subdivisions >= 1 && subdivisions <= 7)
      << "RefinementOptions.subdivisions must be in [1, 7], got " << subdivisions;
  GP_CHECK(search_radius >= 0 && search_radius < kGrid)
      << "RefinementOptions.search_radius must be in [0, 15] patches, got " << search_radius;
  GP_CHECK(min_similarity >= -1 && min_similarity <= 1)
      << "RefinementOptions.min_similarity must be in [-1, 1], got " << min_similarity;
  GP_CHECK(inlier_threshold_px > 0) << "RefinementOptions.inlier_threshold_px must be > 0, got "
                                     << inlier_threshold_px;
  GP_CHECK(min_inliers >= 4) << "RefinementOptions.min_inliers must be >= 4 (PnP), got " << min_inliers;
  GP_CHECK(temperature > 0) << "RefinementOptions.temperature must be > 0, got " << temperature;
  GP_CHECK(converged_mm >= 0) << "RefinementOptions.converged_mm must be >= 0, got " << converged_mm;
}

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

RefinementReport PoseRefiner::Refine(const EstimateReport& coarse, const CameraIntrinsics& camera,
                                     const Rigid3d& initial) {
  Timer total;
  camera.Check();
  GP_CHECK(camera.width > 0 && camera.height > 0) << "PoseRefiner: the camera needs the image size";
  const int dim = backend_.AeDim();
  GP_CHECK(coarse.query_ae_features.size() == static_cast<size_t>(dim) * kPatches &&
           coarse.query_patch_mask.size() == static_cast<size_t>(kPatches))
      << "PoseRefiner: the coarse report holds no query features of dimension " << dim
      << " (was it made by an estimator with this backend?)";
  GP_CHECK(coarse.query_crop_mask.type() == CV_8U && coarse.query_crop_mask.rows == kCrop &&
           coarse.query_crop_mask.cols == kCrop)
      << "PoseRefiner: the coarse report holds no 224x224 query crop mask";
  const Eigen::Matrix3d image_from_crop = InverseCropTransform(coarse.query_crop_from_image);
  const cv::Mat K = (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  const int n = options_.subdivisions;
  const double radius_px = kPatch * (options_.search_radius + 0.5);

  RefinementReport report;
  report.cam_from_obj = initial;
  for (int iteration = 0; iteration < options_.iterations; ++iteration) {
    Timer timer;
    RefinementIteration step;
    const Rigid3d& pose = report.cam_from_obj;
    RenderRequest request;
    request.xyz = true;
    const RenderResult render = renderer_->Render({{0, pose}}, camera, request);
    const cv::Mat foreground = render.ForegroundMask();
    if (cv::countNonZero(foreground) == 0) {
      report.stop_reason = "the object is outside the image at the current pose";
      break;
    }
    cv::Mat rgb;
    render.rgb.convertTo(rgb, CV_32FC3, 1.0 / 255.0);
    rgb.setTo(cv::Scalar::all(0), foreground == 0);

    // Crops of the render at sub-patch offsets d: crop pixel u' = M_Q x - d, so patch centre c of a shifted crop
    // lies at c + d in the query crop.
    std::vector<CropInput> crops;
    std::vector<Eigen::Vector2d> offsets;
    for (int sy = 0; sy < n; ++sy) {
      for (int sx = 0; sx < n; ++sx) {
        const Eigen::Vector2d d(kPatch * (sx - (n - 1) / 2.0) / n, kPatch * (sy - (n - 1) / 2.0) / n);
        Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
        shift(0, 2) = -d.x();
        shift(1, 2) = -d.y();
        const cv::Mat affine = AffineOf(shift * coarse.query_crop_from_image);
        CropInput crop;
        cv::warpAffine(rgb, crop.rgb, affine, cv::Size(kCrop, kCrop), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
        cv::Mat mask;
        cv::warpAffine(foreground, mask, affine, cv::Size(kCrop, kCrop), cv::INTER_NEAREST, cv::BORDER_CONSTANT);
        crop.mask = mask / 255;
        cv::warpAffine(render.xyz, crop.xyz, affine, cv::Size(kCrop, kCrop), cv::INTER_NEAREST, cv::BORDER_CONSTANT);
        crop.rgb.setTo(cv::Scalar::all(0), crop.mask == 0);
        crop.cam_from_obj = pose;
        crops.push_back(std::move(crop));
        offsets.push_back(d);
      }
    }
    const std::vector<float> features = backend_.AeFeatures(crops);

    std::vector<RenderedPatch> rendered;
    for (size_t k = 0; k < crops.size(); ++k) {
      for (int p = 0; p < kPatches; ++p) {
        RenderedPatch patch;
        if (!PatchSurfacePoint(crops[k].mask, &crops[k].xyz, p / kGrid, p % kGrid, &patch.crop_position,
                        &patch.object_point)) {
          continue;
        }
        patch.crop_position += offsets[k];
        patch.crop = static_cast<int>(k);
        patch.patch = p;
        rendered.push_back(patch);
      }
    }

    // Each valid query patch -> the most similar rendered patch nearby -> a 2D (image) - 3D (object) match.
    std::vector<cv::Point3f> object_points;
    std::vector<cv::Point2f> image_points;
    const float* query = coarse.query_ae_features.data();
    for (int q = 0; q < kPatches; ++q) {
      if (!coarse.query_patch_mask[q]) continue;
      Eigen::Vector2d centre;
      Eigen::Vector3d unused;
      if (!PatchSurfacePoint(coarse.query_crop_mask, nullptr, q / kGrid, q % kGrid, &centre, &unused)) continue;
      double best = -2;
      std::vector<std::pair<double, const RenderedPatch*>> candidates;
      for (const RenderedPatch& r : rendered) {
        if ((r.crop_position - centre).cwiseAbs().maxCoeff() > radius_px) continue;
        const float* f = features.data() + static_cast<size_t>(r.crop) * dim * kPatches;
        double similarity = 0;
        for (int c = 0; c < dim; ++c) similarity += query[c * kPatches + q] * f[c * kPatches + r.patch];
        candidates.emplace_back(similarity, &r);
        best = std::max(best, similarity);
      }
      if (candidates.empty() || best < options_.min_similarity) continue;
      // Soft arg-max: the similarity-weighted mean of the candidates' object points (weights
      // exp((s - s_best) / temperature)), which interpolates between the sub-patch positions.
      Eigen::Vector3d point = Eigen::Vector3d::Zero();
      double weight_sum = 0;
      for (const auto& [similarity, r] : candidates) {
        const double w = std::exp((similarity - best) / options_.temperature);
        if (w < 1e-3) continue;
        point += w * r->object_point;
        weight_sum += w;
      }
      point /= weight_sum;
      const Eigen::Vector3d pixel = image_from_crop * Eigen::Vector3d(centre.x(), centre.y(), 1.0);
      image_points.emplace_back(static_cast<float>(pixel.x() / pixel.z()), static_cast<float>(pixel.y() / pixel.z()));
      object_points.emplace_back(static_cast<float>(point.x()), static_cast<float>(point.y()),
                                 static_cast<float>(point.z()));
    }
    step.matches = static_cast<int>(object_points.size());
    if (step.matches < options_.min_inliers) {
      step.ms = timer.ElapsedMs();
      report.iterations.push_back(step);
      report.stop_reason = "too few matches (" + std::to_string(step.matches) + " < " +
                           std::to_string(options_.min_inliers) + ")";
      break;
    }

    // PnP from the current pose: Levenberg-Marquardt on the matches, then on those within the threshold, three
    // rounds (a local refinement: no minimal-set RANSAC, whose EPnP fits can jump to a mirrored pose).
    const Eigen::Vector3d axis_angle = RotationToAxisAngle(pose.rotation);  // = OpenCV's Rodrigues vector
    cv::Mat rvec = (cv::Mat_<double>(3, 1) << axis_angle.x(), axis_angle.y(), axis_angle.z());
    cv::Mat tvec = (cv::Mat_<double>(3, 1) << pose.translation.x(), pose.translation.y(), pose.translation.z());
    std::vector<cv::Point3f> active_object = object_points;
    std::vector<cv::Point2f> active_image = image_points;
    double error_sum = 0;
    for (int round = 0; round < 3; ++round) {
      cv::solvePnPRefineLM(active_object, active_image, K, cv::noArray(), rvec, tvec);
      std::vector<cv::Point2f> reprojected;
      cv::projectPoints(object_points, rvec, tvec, K, cv::noArray(), reprojected);
      active_object.clear();
      active_image.clear();
      error_sum = 0;
      for (size_t i = 0; i < object_points.size(); ++i) {
        const double error = cv::norm(reprojected[i] - image_points[i]);
        if (error > options_.inlier_threshold_px) continue;
        active_object.push_back(object_points[i]);
        active_image.push_back(image_points[i]);
        error_sum += error;
      }
      if (static_cast<int>(active_object.size()) < options_.min_inliers) break;
    }
    step.inliers = static_cast<int>(active_object.size());
    step.mean_inlier_error_px = step.inliers > 0 ? error_sum / step.inliers : 0.0;
    if (step.inliers < options_.min_inliers || tvec.at<double>(2) <= 0) {
      step.ms = timer.ElapsedMs();
      report.iterations.push_back(step);
      report.stop_reason = "too few PnP inliers (" + std::to_string(step.inliers) + " < " +
                           std::to_string(options_.min_inliers) + ")";
      break;
    }
    const Rigid3d next(
        AxisAngleToRotation(Eigen::Vector3d(rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2))),
        Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
    // How far the object moved: translation change plus the rotation change at the object's radius.
    const double angle = Eigen::AngleAxisd(next.rotation * pose.rotation.transpose()).angle();
    const double moved = (next.translation - pose.translation).norm() + angle * diameter_mm_ / 2;
    step.accepted = true;
    step.ms = timer.ElapsedMs();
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

}  // namespace gigapose
