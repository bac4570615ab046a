#pragma once

// Pinhole camera intrinsics (OpenCV convention: x right, y down, z forward; pixels).
//
// Pixel-centre convention: a point projects to u = fx * X / Z + cx. Pixel (i, j) covers
// [i, i+1) x [j, j+1), so its centre is (i + 0.5, j + 0.5) -- what OpenGL and the BOP renderer do
// (../shared/data/README.md, "Pixel-centre convention"). The GigaPose reference does its 2D maths
// on these continuous coordinates directly.

#include <Eigen/Core>
#include <string>

namespace gigapose {

struct CameraIntrinsics {
  double fx = 0, fy = 0;  // focal lengths (px)
  double cx = 0, cy = 0;  // principal point (px)
  int width = 0, height = 0;  // image size (px); 0 when unknown

  CameraIntrinsics() = default;
  CameraIntrinsics(double fx_, double fy_, double cx_, double cy_, int width_ = 0, int height_ = 0)
      : fx(fx_), fy(fy_), cx(cx_), cy(cy_), width(width_), height(height_) {}

  static CameraIntrinsics FromK(const Eigen::Matrix3d& K, int width = 0, int height = 0);
  Eigen::Matrix3d K() const;

  // Throws gigapose::Error naming the bad value (non-positive focal length, ...).
  void Check() const;

  Eigen::Vector2d Project(const Eigen::Vector3d& x_in_cam) const;
  // The camera-frame point at pixel `uv` with depth `z` (mm, along the optical axis).
  Eigen::Vector3d Unproject(const Eigen::Vector2d& uv, double z) const;

  std::string ToString() const;
};

// The fixed template camera of the reference (render_bop_templates.py / TemplateDataset.K):
// K_T = [[572.4114, 0, 320], [0, 573.57043, 240], [0, 0, 1]], 640x480.
CameraIntrinsics TemplateCamera();

}  // namespace gigapose
