#pragma once

// 6D pose from a retrieved template and the RANSAC 2D similarity (docs/REFERENCE.md §8;
// src/models/poses.py::ObjectPoseRecovery._forward_recovery).
//
//   R = Rz(M) * R_T, with Rz(M) = [[M00/σ, M01/σ, 0], [M10/σ, M11/σ, 0], [0, 0, 1]], σ = ||M[0:2, 0]||
//   A = inv(M_Q) * M * M_T                           (full template image -> full query image)
//   c_T = K_T t_T / (K_T t_T)_z, c_Q = A c_T          (object-origin projection, pixels)
//   z_Q = z_T / ||A[0:2, 0]|| * fx_Q / fx_T           (only fx is used)
//   t = z_Q * u / u_z, u = inv(K_Q) c_Q               (mm)
// M: query_crop_from_template_crop; M_T / M_Q: crop_from_image of the template / query (CropResizePad,
// [[s, 0, tx], [0, s, ty], [0, 0, 1]]; inv(M_Q) in closed form, which throws for other matrices).
// Poses are cam_from_obj (object -> camera, BOP cam_R_m2c / cam_t_m2c), mm, OpenCV camera axes.
// Torch-free.

#include <Eigen/Core>

#include "gigapose/geometry/rigid3.h"

namespace gigapose {

struct PoseRecoveryOptions {
  // Improvement over the reference (off = the reference): the reference treats the in-plane rotation as a
  // rotation about the optical axis, i.e. as if the object were on the axis. An off-centre object is seen
  // along the ray through its centre, so the retrieved template matches a virtual camera looking at it; with
  // this on, R = R_ray * Rz(M) * R_T, R_ray the smallest rotation taking the optical axis to that ray.
  bool correct_off_axis = false;
};

struct PoseRecoveryReport {
  Rigid3d cam_from_obj;                    // the recovered query pose (mm)
  Eigen::Matrix3d inplane_rotation;        // Rz(M)
  Eigen::Matrix3d query_image_from_template_image;  // A
  Eigen::Vector2d template_center = Eigen::Vector2d::Zero();  // c_T (px)
  Eigen::Vector2d query_center = Eigen::Vector2d::Zero();     // c_Q (px)
  double scale2d = 0;                      // ||A[0:2, 0]||
};

PoseRecoveryReport RecoverPoseFromSimilarity(const Eigen::Matrix3d& query_crop_from_template_crop,
                                             const Rigid3d& template_cam_from_obj,
                                             const Eigen::Matrix3d& template_crop_from_image,
                                             const Eigen::Matrix3d& template_K,
                                             const Eigen::Matrix3d& query_crop_from_image,
                                             const Eigen::Matrix3d& query_K,
                                             const PoseRecoveryOptions& options = PoseRecoveryOptions());

}  // namespace gigapose
