#include "gigapose/eval/pose_error.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/LU>

#include "gigapose/util/check.h"

namespace gigapose {
namespace {

// transformations.rotation_matrix(angle, direction)[:3, :3] (Gohlke), as used by bop_toolkit.
Eigen::Matrix3d RotationMatrix(double angle, const Eigen::Vector3d& axis) {
  const double sina = std::sin(angle), cosa = std::cos(angle);
  const Eigen::Vector3d d = axis / axis.norm();
  Eigen::Matrix3d R = Eigen::Matrix3d::Zero();
  R.diagonal().setConstant(cosa);
  R += (d * d.transpose()) * (1.0 - cosa);
  const Eigen::Vector3d s = d * sina;
  Eigen::Matrix3d skew;
  skew << 0.0, -s[2], s[1], s[2], 0.0, -s[0], -s[1], s[0], 0.0;
  R += skew;
  return R;
}

}  // namespace

std::vector<double> BopArange(double start, double stop, double step) {
  GP_CHECK(step != 0) << "BopArange: step must not be 0";
  const double len = std::ceil((stop - start) / step);
  std::vector<double> values;
  if (len <= 0) return values;
  const double delta = (start + step) - start;  // numpy fills start + i * (a[1] - a[0])
  for (int i = 0; i < static_cast<int>(len); ++i) values.push_back(start + i * delta);
  return values;
}

std::vector<SymmetryTransform> GetSymmetryTransformations(const ModelInfo& info, double max_sym_disc_step) {
  GP_CHECK(max_sym_disc_step > 0) << "max_sym_disc_step must be positive, got " << max_sym_disc_step;
  std::vector<SymmetryTransform> discrete(1);
  for (const Eigen::Matrix4d& m : info.symmetries_discrete) {
    SymmetryTransform s;
    s.R = m.block<3, 3>(0, 0);
    s.t = m.block<3, 1>(0, 3);
    discrete.push_back(s);
  }
  std::vector<SymmetryTransform> continuous;
  for (const ContinuousSymmetry& c : info.symmetries_continuous) {
    const int steps = static_cast<int>(std::ceil(M_PI / max_sym_disc_step));
    const double step = 2.0 * M_PI / steps;
    for (int i = 0; i < steps; ++i) {
      SymmetryTransform s;
      s.R = RotationMatrix(i * step, c.axis);
      s.t = -(s.R * c.offset) + c.offset;
      continuous.push_back(s);
    }
  }
  if (continuous.empty()) return discrete;
  std::vector<SymmetryTransform> out;
  out.reserve(discrete.size() * continuous.size());
  for (const SymmetryTransform& d : discrete) {
    for (const SymmetryTransform& c : continuous) {
      SymmetryTransform s;
      s.R = c.R * d.R;
      s.t = c.R * d.t + c.t;
      out.push_back(s);
    }
  }
  return out;
}

Eigen::Matrix3Xd TransformPoints(const Eigen::Matrix3Xd& points, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Eigen::Matrix3Xd out = R * points;
  out.colwise() += t;
  return out;
}

Eigen::Matrix2Xd ProjectPoints(const Eigen::Matrix3Xd& points, const Eigen::Matrix3d& K, const Eigen::Matrix3d& R,
                               const Eigen::Vector3d& t) {
  Eigen::Matrix<double, 3, 4> P;
  P.leftCols<3>() = K * R;
  P.col(3) = K * t;
  Eigen::Matrix2Xd out(2, points.cols());
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d p = P.leftCols<3>() * points.col(i) + P.col(3);
    out(0, i) = p[0] / p[2];
    out(1, i) = p[1] / p[2];
  }
  return out;
}

double Mssd(const Eigen::Matrix3d& R_est, const Eigen::Vector3d& t_est, const Eigen::Matrix3d& R_gt,
            const Eigen::Vector3d& t_gt, const Eigen::Matrix3Xd& points, const std::vector<SymmetryTransform>& syms) {
  GP_CHECK(points.cols() > 0 && !syms.empty()) << "Mssd: empty point set or symmetry list";
  const Eigen::Matrix3Xd est = TransformPoints(points, R_est, t_est);
  double best = std::numeric_limits<double>::infinity();
  for (const SymmetryTransform& s : syms) {
    const Eigen::Matrix3Xd gt = TransformPoints(points, R_gt * s.R, R_gt * s.t + t_gt);
    best = std::min(best, (est - gt).colwise().norm().maxCoeff());
  }
  return best;
}

double Mspd(const Eigen::Matrix3d& R_est, const Eigen::Vector3d& t_est, const Eigen::Matrix3d& R_gt,
            const Eigen::Vector3d& t_gt, const Eigen::Matrix3d& K, const Eigen::Matrix3Xd& points,
            const std::vector<SymmetryTransform>& syms) {
  GP_CHECK(points.cols() > 0 && !syms.empty()) << "Mspd: empty point set or symmetry list";
  const Eigen::Matrix2Xd est = ProjectPoints(points, K, R_est, t_est);
  double best = std::numeric_limits<double>::infinity();
  for (const SymmetryTransform& s : syms) {
    const Eigen::Matrix2Xd gt = ProjectPoints(points, K, R_gt * s.R, R_gt * s.t + t_gt);
    best = std::min(best, (est - gt).colwise().norm().maxCoeff());
  }
  return best;
}

double Add(const Eigen::Matrix3d& R_est, const Eigen::Vector3d& t_est, const Eigen::Matrix3d& R_gt,
           const Eigen::Vector3d& t_gt, const Eigen::Matrix3Xd& points) {
  GP_CHECK(points.cols() > 0) << "Add: empty point set";
  return (TransformPoints(points, R_est, t_est) - TransformPoints(points, R_gt, t_gt)).colwise().norm().mean();
}

double Adi(const Eigen::Matrix3d& R_est, const Eigen::Vector3d& t_est, const Eigen::Matrix3d& R_gt,
           const Eigen::Vector3d& t_gt, const Eigen::Matrix3Xd& points) {
  GP_CHECK(points.cols() > 0) << "Adi: empty point set";
  const Eigen::Matrix3Xd est = TransformPoints(points, R_est, t_est);
  const Eigen::Matrix3Xd gt = TransformPoints(points, R_gt, t_gt);
  double sum = 0;
  for (Eigen::Index i = 0; i < gt.cols(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index j = 0; j < est.cols(); ++j) best = std::min(best, (est.col(j) - gt.col(i)).squaredNorm());
    sum += std::sqrt(best);
  }
  return sum / static_cast<double>(gt.cols());
}

double RotationErrorDeg(const Eigen::Matrix3d& R_est, const Eigen::Matrix3d& R_gt) {
  double c = 0.5 * ((R_est * R_gt.inverse()).trace() - 1.0);
  c = std::min(1.0, std::max(-1.0, c));
  return 180.0 * std::acos(c) / M_PI;
}

double TranslationError(const Eigen::Vector3d& t_est, const Eigen::Vector3d& t_gt) { return (t_gt - t_est).norm(); }

double ProjectionError(const Eigen::Matrix3d& R_est, const Eigen::Vector3d& t_est, const Eigen::Matrix3d& R_gt,
                       const Eigen::Vector3d& t_gt, const Eigen::Matrix3d& K, const Eigen::Matrix3Xd& points) {
  GP_CHECK(points.cols() > 0) << "ProjectionError: empty point set";
  return (ProjectPoints(points, K, R_est, t_est) - ProjectPoints(points, K, R_gt, t_gt)).colwise().norm().mean();
}

bool OverlappingSphereProjections(double radius, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2) {
  if (p1[2] == 0 || p2[2] == 0) return false;
  const Eigen::Vector2d proj1(p1[0] / p1[2], p1[1] / p1[2]);
  const Eigen::Vector2d proj2(p2[0] / p2[2], p2[1] / p2[2]);
  return (proj1 - proj2).norm() < radius * (1.0 / p1[2] + 1.0 / p2[2]);
}

bool SpheresOverlap(const Eigen::Vector3d& t_est, const Eigen::Vector3d& t_gt, double diameter) {
  return (t_est - t_gt).norm() < diameter;
}

cv::Mat DepthToDistance(const cv::Mat& depth_mm, const Eigen::Matrix3d& K) {
  GP_CHECK(depth_mm.type() == CV_32F) << "DepthToDistance: depth must be CV_32F (mm), got type " << depth_mm.type();
  cv::Mat dist(depth_mm.size(), CV_64F);
  const double cx = K(0, 2), cy = K(1, 2), inv_fx = 1.0 / K(0, 0), inv_fy = 1.0 / K(1, 1);
  for (int y = 0; y < depth_mm.rows; ++y) {
    const float* d = depth_mm.ptr<float>(y);
    double* out = dist.ptr<double>(y);
    for (int x = 0; x < depth_mm.cols; ++x) {
      const double z = d[x];
      const double X = ((x - cx) * z) * inv_fx;
      const double Y = ((y - cy) * z) * inv_fy;
      out[x] = std::sqrt(X * X + Y * Y + z * z);
    }
  }
  return dist;
}

void VsdOptions::Check() const {
  GP_CHECK(delta > 0) << "VsdOptions: delta must be positive, got " << delta;
  GP_CHECK(!taus.empty()) << "VsdOptions: taus must not be empty";
  for (double tau : taus) GP_CHECK(tau > 0) << "VsdOptions: taus must be positive, got " << tau;
}

VsdReport Vsd(const cv::Mat& depth_test, const cv::Mat& depth_est, const cv::Mat& depth_gt, const Eigen::Matrix3d& K,
              double diameter, const VsdOptions& options) {
  options.Check();
  GP_CHECK(depth_test.size() == depth_est.size() && depth_test.size() == depth_gt.size())
      << "Vsd: depth maps differ in size: test " << depth_test.cols << "x" << depth_test.rows << ", est "
      << depth_est.cols << "x" << depth_est.rows << ", gt " << depth_gt.cols << "x" << depth_gt.rows;
  GP_CHECK(!options.normalized_by_diameter || diameter > 0) << "Vsd: diameter must be positive, got " << diameter;
  return VsdFromDistances(DepthToDistance(depth_test, K), DepthToDistance(depth_est, K), DepthToDistance(depth_gt, K),
                          diameter, options);
}

VsdReport VsdFromDistances(const cv::Mat& dist_test, const cv::Mat& dist_est, const cv::Mat& dist_gt, double diameter,
                           const VsdOptions& options) {
  options.Check();
  GP_CHECK(dist_test.type() == CV_64F && dist_est.type() == CV_64F && dist_gt.type() == CV_64F)
      << "VsdFromDistances: distance maps must be CV_64F";
  GP_CHECK(dist_test.size() == dist_est.size() && dist_test.size() == dist_gt.size())
      << "VsdFromDistances: distance maps differ in size";
  GP_CHECK(!options.normalized_by_diameter || diameter > 0) << "Vsd: diameter must be positive, got " << diameter;
  const cv::Mat& depth_test = dist_test;
  const float delta = static_cast<float>(options.delta);
  VsdReport report;
  std::vector<double> dists;
  for (int y = 0; y < depth_test.rows; ++y) {
    const double* dt = dist_test.ptr<double>(y);
    const double* de = dist_est.ptr<double>(y);
    const double* dg = dist_gt.ptr<double>(y);
    for (int x = 0; x < depth_test.cols; ++x) {
      const float t32 = static_cast<float>(dt[x]);
      const bool test_missing = dt[x] == 0;
      report.count_valid_test += !test_missing;
      report.count_render_gt += dg[x] > 0;
      report.count_render_est += de[x] > 0;
      const bool visib_gt = ((static_cast<float>(dg[x]) - t32 <= delta) || test_missing) && dg[x] > 0;
      const bool visib_est = (((static_cast<float>(de[x]) - t32 <= delta) || test_missing) && de[x] > 0) ||
                             (visib_gt && de[x] > 0);
      report.count_visib_gt += visib_gt;
      report.count_visib_est += visib_est;
      if (visib_gt && visib_est) {
        ++report.count_inter;
        double d = std::abs(dg[x] - de[x]);
        if (options.normalized_by_diameter) d /= diameter;
        dists.push_back(d);
      }
      report.count_union += visib_gt || visib_est;
    }
  }
  const int comp = report.count_union - report.count_inter;
  for (double tau : options.taus) {
    if (report.count_union == 0) {
      report.errors.push_back(1.0);
      if (options.cost == VsdCost::kStep) report.count_dist_ge_tau.push_back(0);
      continue;
    }
    if (options.cost == VsdCost::kStep) {
      int count = 0;
      for (double d : dists) count += d >= tau;
      report.count_dist_ge_tau.push_back(count);
      report.errors.push_back((count + comp) / static_cast<double>(report.count_union));
    } else {
      double sum = 0;
      for (double d : dists) sum += std::min(d / tau, 1.0);
      report.errors.push_back((sum + comp) / static_cast<double>(report.count_union));
    }
  }
  return report;
}

PoseErrors ComputePoseErrors(const Rigid3d& estimate, const Rigid3d& ground_truth, const Eigen::Matrix3Xd& points,
                             double diameter_mm, const CameraIntrinsics& camera,
                             const std::vector<SymmetryTransform>& symmetries) {
  GP_CHECK(diameter_mm > 0) << "ComputePoseErrors: diameter must be > 0, got " << diameter_mm;
  const std::vector<SymmetryTransform> syms = symmetries.empty() ? std::vector<SymmetryTransform>{SymmetryTransform()}
                                                                 : symmetries;
  PoseErrors e;
  e.mssd_mm = Mssd(estimate.rotation, estimate.translation, ground_truth.rotation, ground_truth.translation, points,
                   syms);
  e.mssd_rel = e.mssd_mm / diameter_mm;
  e.mspd_px = Mspd(estimate.rotation, estimate.translation, ground_truth.rotation, ground_truth.translation,
                   camera.K(), points, syms);
  e.rotation_error_deg = RotationErrorDeg(estimate.rotation, ground_truth.rotation);
  e.translation_error_mm = TranslationError(estimate.translation, ground_truth.translation);
  return e;
}

}  // namespace gigapose
