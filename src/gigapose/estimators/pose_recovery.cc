#include "gigapose/estimators/pose_recovery.h"

#include <Eigen/Geometry>
#include <cmath>

#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/sim2.h"
#include "gigapose/util/check.h"

namespace gigapose {

PoseRecoveryReport RecoverPoseFromSimilarity(const Eigen::Matrix3d& query_crop_from_template_crop,
                                             const Rigid3d& template_cam_from_obj,
                                             const Eigen::Matrix3d& template_crop_from_image,
                                             const Eigen::Matrix3d& template_K,
                                             const Eigen::Matrix3d& query_crop_from_image,
                                             const Eigen::Matrix3d& query_K,
                                             const PoseRecoveryOptions& options) {
  const Eigen::Matrix3d& M = query_crop_from_template_crop;
  const double sigma = M.block<2, 1>(0, 0).norm();
  GP_CHECK(sigma > 0 && std::isfinite(sigma)) << "RecoverPoseFromSimilarity: degenerate similarity, scale " << sigma;
  const double z_t = template_cam_from_obj.translation.z();
  GP_CHECK(z_t > 0) << "RecoverPoseFromSimilarity: template depth " << z_t << " mm must be > 0";
  GP_CHECK(template_K(0, 0) > 0 && query_K(0, 0) > 0)
      << "RecoverPoseFromSimilarity: focal lengths " << template_K(0, 0) << ", " << query_K(0, 0);
  PoseRecoveryReport r;
  r.inplane_rotation = Eigen::Matrix3d::Identity();
  r.inplane_rotation.topLeftCorner<2, 2>() = M.topLeftCorner<2, 2>() / sigma;
  r.query_image_from_template_image = InverseCropTransform(query_crop_from_image) * M * template_crop_from_image;
  const Eigen::Vector3d kt = template_K * template_cam_from_obj.translation;
  r.template_center = kt.head<2>() / kt.z();
  const Eigen::Vector3d cq = r.query_image_from_template_image * kt / kt.z();
  r.query_center = cq.head<2>() / cq.z();
  r.scale2d = r.query_image_from_template_image.block<2, 1>(0, 0).norm();
  const double z_q = z_t / r.scale2d * (query_K(0, 0) / template_K(0, 0));
  Eigen::Vector3d u = query_K.inverse() * cq;
  u /= u.z();
  Eigen::Matrix3d rotation = r.inplane_rotation * template_cam_from_obj.rotation;
  if (options.correct_off_axis) {
    rotation = CamFromRay(u) * rotation;
  }
  r.cam_from_obj = Rigid3d(rotation, z_q * u);
  return r;
}

}  // namespace gigapose
