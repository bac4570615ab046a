#pragma once

// Rotation utilities (radians unless a name says _deg).

#include <Eigen/Core>

namespace gigapose {

// Geodesic angle between two rotations, acos((trace(a^T b) - 1) / 2) clamped, in radians.
double GeodesicDistance(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

// Rotation about the camera z axis by `angle` (OpenCV camera: x right, y down, so a positive
// angle turns the image clockwise on screen). Rz = [[c,-s,0],[s,c,0],[0,0,1]].
Eigen::Matrix3d RotationZ(double angle);

Eigen::Matrix3d AxisAngleToRotation(const Eigen::Vector3d& axis_angle);
Eigen::Vector3d RotationToAxisAngle(const Eigen::Matrix3d& rotation);

// Nearest rotation matrix (SVD projection, det +1).
Eigen::Matrix3d OrthonormalizeRotation(const Eigen::Matrix3d& matrix);

// The smallest rotation taking the optical axis (0, 0, 1) to the ray through `point` (camera frame, point_z > 0
// or any non-zero point): the camera-from-ray rotation of an object seen off-axis.
Eigen::Matrix3d CamFromRay(const Eigen::Vector3d& point);

// Uniformly random rotation from three uniform numbers in [0, 1) (Shoemake).
Eigen::Matrix3d RandomRotation(double u1, double u2, double u3);

// The reference's in-plane angle between a query and a template rotation:
// the first angle of scipy Rotation.from_matrix(query * template^T).as_euler("zxy"), wrapped to
// [0, 2*pi) (src/lib3d/torch.py::get_relative_scale_inplane).
double InplaneAngleZxy(const Eigen::Matrix3d& query_rotation, const Eigen::Matrix3d& template_rotation);

}  // namespace gigapose
