#include "gigapose/geometry/camera.h"

#include <cmath>
#include <sstream>

#include "gigapose/util/check.h"

namespace gigapose {

CameraIntrinsics CameraIntrinsics::FromK(const Eigen::Matrix3d& K, int width, int height) {
  return CameraIntrinsics(K(0, 0), K(1, 1), K(0, 2), K(1, 2), width, height);
}

Eigen::Matrix3d CameraIntrinsics::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

void CameraIntrinsics::Check() const {
  GP_CHECK(std::isfinite(fx) && fx > 0) << "camera focal length fx must be positive, got " << fx;
  GP_CHECK(std::isfinite(fy) && fy > 0) << "camera focal length fy must be positive, got " << fy;
  GP_CHECK(std::isfinite(cx) && std::isfinite(cy)) << "camera principal point must be finite, got (" << cx << ", "
                                                    << cy << ")";
  GP_CHECK(width >= 0 && height >= 0) << "camera image size must be non-negative, got " << width << "x" << height;
}

Eigen::Vector2d CameraIntrinsics::Project(const Eigen::Vector3d& x) const {
  return Eigen::Vector2d(fx * x.x() / x.z() + cx, fy * x.y() / x.z() + cy);
}

Eigen::Vector3d CameraIntrinsics::Unproject(const Eigen::Vector2d& uv, double z) const {
  return Eigen::Vector3d((uv.x() - cx) / fx * z, (uv.y() - cy) / fy * z, z);
}

std::string CameraIntrinsics::ToString() const {
  std::ostringstream out;
  out << "fx=" << fx << " fy=" << fy << " cx=" << cx << " cy=" << cy << " size=" << width << "x" << height;
  return out.str();
}

CameraIntrinsics TemplateCamera() { return CameraIntrinsics(572.4114, 573.57043, 320.0, 240.0, 640, 480); }

}  // namespace gigapose
