#include "gigapose/geometry/sim2.h"

#include <cmath>

#include "gigapose/util/check.h"

namespace gigapose {

Eigen::Matrix3d MakeSimilarity2d(double scale, double c, double s, const Eigen::Vector2d& t) {
  Eigen::Matrix3d m;
  m << scale * c, -scale * s, t.x(), scale * s, scale * c, t.y(), 0, 0, 1;
  return m;
}

Eigen::Matrix3d InverseCropTransform(const Eigen::Matrix3d& m) {
  GP_CHECK(m(0, 1) == 0 && m(1, 0) == 0 && m(0, 0) == m(1, 1) && m(0, 0) > 0 && m(2, 0) == 0 && m(2, 1) == 0 &&
           m(2, 2) == 1)
      << "not a crop transform [[s,0,tx],[0,s,ty],[0,0,1]]";
  const double s = m(0, 0);
  Eigen::Matrix3d inv;
  inv << 1 / s, 0, -m(0, 2) / s, 0, 1 / s, -m(1, 2) / s, 0, 0, 1;
  return inv;
}

double SimilarityScale(const Eigen::Matrix3d& m) { return std::hypot(m(0, 0), m(1, 0)); }
double SimilarityAngle(const Eigen::Matrix3d& m) { return std::atan2(m(1, 0), m(0, 0)); }

Eigen::Vector2d ApplyAffine2d(const Eigen::Matrix3d& m, const Eigen::Vector2d& p) {
  return m.topLeftCorner<2, 2>() * p + m.topRightCorner<2, 1>();
}

}  // namespace gigapose
