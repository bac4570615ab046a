#include "gigapose/geometry/rotation.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "gigapose/util/check.h"

namespace gigapose {

double GeodesicDistance(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const double cosine = std::clamp(((a.transpose() * b).trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(cosine);
}

Eigen::Matrix3d RotationZ(double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  Eigen::Matrix3d r;
  r << c, -s, 0, s, c, 0, 0, 0, 1;
  return r;
}

Eigen::Matrix3d AxisAngleToRotation(const Eigen::Vector3d& axis_angle) {
  const double angle = axis_angle.norm();
  if (angle < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, axis_angle / angle).toRotationMatrix();
}

Eigen::Vector3d RotationToAxisAngle(const Eigen::Matrix3d& rotation) {
  const Eigen::AngleAxisd aa(rotation);
  return aa.axis() * aa.angle();
}

Eigen::Matrix3d OrthonormalizeRotation(const Eigen::Matrix3d& matrix) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(matrix, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

Eigen::Matrix3d RandomRotation(double u1, double u2, double u3) {
  const double a = std::sqrt(1.0 - u1), b = std::sqrt(u1);
  const Eigen::Quaterniond q(a * std::sin(2 * M_PI * u2), a * std::cos(2 * M_PI * u2), b * std::sin(2 * M_PI * u3),
                             b * std::cos(2 * M_PI * u3));
  return q.normalized().toRotationMatrix();
}

double InplaneAngleZxy(const Eigen::Matrix3d& query_rotation, const Eigen::Matrix3d& template_rotation) {
  // Extrinsic z-x-y Euler angles: R = Ry(c) * Rx(b) * Rz(a). With that factorisation,
  // R(1,0) = cos(b) sin(a) and R(1,1) = cos(b) cos(a), so a = atan2(R10, R11).
  const Eigen::Matrix3d r = query_rotation * template_rotation.transpose();
  double angle = std::atan2(r(1, 0), r(1, 1));
  if (angle < 0) angle += 2 * M_PI;
  return angle;
}

Eigen::Matrix3d CamFromRay(const Eigen::Vector3d& point) {
  GP_CHECK(point.norm() > 0) << "CamFromRay: the point is the camera centre";
  return Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), point.normalized()).toRotationMatrix();
}

}  // namespace gigapose
