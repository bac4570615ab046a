#include "gigapose/geometry/rigid3.h"

namespace gigapose {

Rigid3d Rigid3d::FromMatrix(const Eigen::Matrix4d& matrix) {
  return Rigid3d(matrix.topLeftCorner<3, 3>(), matrix.topRightCorner<3, 1>());
}

Eigen::Matrix4d Rigid3d::ToMatrix() const {
  Eigen::Matrix4d matrix = Eigen::Matrix4d::Identity();
  matrix.topLeftCorner<3, 3>() = rotation;
  matrix.topRightCorner<3, 1>() = translation;
  return matrix;
}

Rigid3d Rigid3d::Inverse() const {
  const Eigen::Matrix3d rt = rotation.transpose();
  return Rigid3d(rt, -rt * translation);
}

Rigid3d RigidFromBop(const double* r, const double* t) {
  Eigen::Matrix3d rotation;
  rotation << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
  return Rigid3d(rotation, Eigen::Vector3d(t[0], t[1], t[2]));
}

}  // namespace gigapose
