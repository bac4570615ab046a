#include "gigapose/estimators/pnp_pose.h"

#include <cmath>
#include <opencv2/calib3d.hpp>

#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/sim2.h"
#include "gigapose/util/check.h"

namespace gigapose {

void PnpOptions::Check() const {
  GP_CHECK(reprojection_error > 0) << "PnpOptions.reprojection_error = " << reprojection_error << " must be > 0";
  GP_CHECK(patch_size > 0) << "PnpOptions.patch_size = " << patch_size << " must be > 0";
  GP_CHECK(iterations > 0) << "PnpOptions.iterations = " << iterations << " must be > 0";
  GP_CHECK(confidence > 0 && confidence < 1) << "PnpOptions.confidence = " << confidence << " must be in (0, 1)";
  GP_CHECK(min_points >= 5) << "PnpOptions.min_points = " << min_points << " must be >= 5";
}

PnpReport EstimatePosePnpFromPixels(const std::vector<Eigen::Vector2d>& template_crop_px,
                                    const std::vector<Eigen::Vector2d>& query_crop_px,
                                    const TemplateDepthView& tmpl, const Eigen::Matrix3d& query_crop_from_image,
                                    const Eigen::Matrix3d& query_K, const PnpOptions& options) {
  options.Check();
  GP_CHECK(template_crop_px.size() == query_crop_px.size())
      << "EstimatePosePnpFromPixels: " << template_crop_px.size() << " template vs " << query_crop_px.size()
      << " query points";
  GP_CHECK(!tmpl.depth.empty() && (tmpl.depth.type() == CV_32F || tmpl.depth.type() == CV_16U))
      << "EstimatePosePnpFromPixels: template depth must be CV_32F or CV_16U (mm), got type " << tmpl.depth.type();
  const Eigen::Matrix3d image_from_tcrop = InverseCropTransform(tmpl.crop_from_image);
  const Eigen::Matrix3d image_from_qcrop = InverseCropTransform(query_crop_from_image);
  const Eigen::Matrix3d kt_inv = tmpl.K.inverse();
  const Rigid3d obj_from_cam = tmpl.cam_from_obj.Inverse();
  PnpReport r;
  r.num_correspondences = static_cast<int>(template_crop_px.size());
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  std::vector<int> index;
  for (size_t i = 0; i < template_crop_px.size(); ++i) {
    const Eigen::Vector2d p = ApplyAffine2d(image_from_tcrop, template_crop_px[i]);
    const int x = static_cast<int>(std::floor(p.x())), y = static_cast<int>(std::floor(p.y()));
    if (x < 0 || y < 0 || x >= tmpl.depth.cols || y >= tmpl.depth.rows) continue;
    const double z = tmpl.depth.type() == CV_32F ? tmpl.depth.at<float>(y, x) : tmpl.depth.at<uint16_t>(y, x);
    if (!(z > 0) || !std::isfinite(z)) continue;
    const Eigen::Vector3d x_obj = obj_from_cam * (z * (kt_inv * Eigen::Vector3d(p.x(), p.y(), 1.0)));
    const Eigen::Vector2d q = ApplyAffine2d(image_from_qcrop, query_crop_px[i]);
    obj.emplace_back(x_obj.x(), x_obj.y(), x_obj.z());
    img.emplace_back(q.x(), q.y());
    index.push_back(static_cast<int>(i));
  }
  r.num_with_depth = static_cast<int>(obj.size());
  if (r.num_with_depth < options.min_points) {
    r.failed = true;
    r.reason = "only " + std::to_string(r.num_with_depth) + " correspondences with template depth (< " +
               std::to_string(options.min_points) + ")";
    return r;
  }
  cv::Mat K(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) K.at<double>(i, j) = query_K(i, j);
  const double radius_image = options.reprojection_error / query_crop_from_image(0, 0);
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  const bool ok = cv::solvePnPRansac(obj, img, K, cv::noArray(), rvec, tvec, false, options.iterations,
                                     static_cast<float>(radius_image), options.confidence, inliers,
                                     cv::SOLVEPNP_EPNP);
  if (!ok || inliers.empty()) {
    r.failed = true;
    r.reason = "cv::solvePnPRansac found no solution";
    return r;
  }
  cv::Mat rm;
  cv::Rodrigues(rvec, rm);
  Eigen::Matrix3d R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = rm.at<double>(i, j);
  r.cam_from_obj = Rigid3d(R, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
  r.num_inliers = static_cast<int>(inliers.size());
  for (int k : inliers) r.inlier_indices.push_back(index[k]);
  return r;
}

PnpReport EstimatePosePnp(const std::vector<PatchMatch>& matches, const TemplateDepthView& tmpl,
                          const Eigen::Matrix3d& query_crop_from_image, const Eigen::Matrix3d& query_K,
                          const PnpOptions& options) {
  std::vector<Eigen::Vector2d> s, q;
  for (const PatchMatch& m : matches) {
    s.emplace_back(m.templ.x * options.patch_size, m.templ.y * options.patch_size);
    q.emplace_back(m.query.x * options.patch_size, m.query.y * options.patch_size);
  }
  return EstimatePosePnpFromPixels(s, q, tmpl, query_crop_from_image, query_K, options);
}

}  // namespace gigapose
