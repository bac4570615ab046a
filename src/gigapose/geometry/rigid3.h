#pragma once

// Rigid 3D transforms. One unit convention for the whole project: millimetres.
//
// Naming: `target_from_source`, e.g. `cam_from_obj` maps object (model) coordinates to camera
// coordinates: x_in_cam = cam_from_obj * x_in_obj = R * x_in_obj + t. This is BOP's
// cam_R_m2c / cam_t_m2c (R row-major in the files, t in mm). Cameras follow OpenCV
// (x right, y down, z forward).

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace gigapose {

struct Rigid3d {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  // mm

  Rigid3d() = default;
  Rigid3d(const Eigen::Matrix3d& r, const Eigen::Vector3d& t) : rotation(r), translation(t) {}

  static Rigid3d FromMatrix(const Eigen::Matrix4d& matrix);
  Eigen::Matrix4d ToMatrix() const;
  Rigid3d Inverse() const;

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return rotation * x + translation; }
  // Composition: (a_from_b * b_from_c) = a_from_c.
  Rigid3d operator*(const Rigid3d& other) const {
    return Rigid3d(rotation * other.rotation, rotation * other.translation + translation);
  }
};

// BOP layout: R as 9 row-major values, t as 3 values in mm.
Rigid3d RigidFromBop(const double* r_row_major9, const double* t3);

}  // namespace gigapose
