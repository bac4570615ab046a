#include "gigapose/mesh/symmetry_detection.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <unordered_map>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "gigapose/util/check.h"

namespace gigapose {

void SymmetryDetectionOptions::Check() const {
  GP_CHECK(tolerance_mm >= 0 && std::isfinite(tolerance_mm)) << "SymmetryDetectionOptions.tolerance_mm must be >= 0, got "
                                                             << tolerance_mm;
  GP_CHECK(tolerance_diameter_fraction >= 0 && tolerance_diameter_fraction < 1)
      << "SymmetryDetectionOptions.tolerance_diameter_fraction must be in [0, 1), got " << tolerance_diameter_fraction;
  GP_CHECK(tolerance_mm > 0 || tolerance_diameter_fraction > 0)
      << "SymmetryDetectionOptions: tolerance_mm and tolerance_diameter_fraction are both 0";
  GP_CHECK(max_order >= 2 && max_order <= 360) << "SymmetryDetectionOptions.max_order must be in [2, 360], got "
                                               << max_order;
  GP_CHECK(continuous_steps >= 3) << "SymmetryDetectionOptions.continuous_steps must be >= 3, got " << continuous_steps;
  GP_CHECK(query_samples > 0) << "SymmetryDetectionOptions.query_samples must be > 0, got " << query_samples;
  GP_CHECK(reference_samples > 0) << "SymmetryDetectionOptions.reference_samples must be > 0, got "
                                  << reference_samples;
}

namespace {

// Area-weighted random points on the mesh surface (mm).
std::vector<Eigen::Vector3d> SampleSurface(const TriangleMesh& mesh, int count, std::mt19937* rng) {
  std::vector<double> cumulative;
  cumulative.reserve(mesh.faces.size());
  double total = 0;
  for (const Eigen::Vector3i& f : mesh.faces) {
    const Eigen::Vector3d a = mesh.vertices[f[0]].cast<double>(), b = mesh.vertices[f[1]].cast<double>(),
                          c = mesh.vertices[f[2]].cast<double>();
    total += 0.5 * (b - a).cross(c - a).norm();
    cumulative.push_back(total);
  }
  GP_CHECK(total > 0) << "mesh '" << mesh.source_path << "' has no surface area (all " << mesh.faces.size()
                      << " faces degenerate): no symmetry can be measured";
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<Eigen::Vector3d> points;
  points.reserve(count);
  for (int i = 0; i < count; ++i) {
    const double pick = uniform(*rng) * total;
    const size_t face = std::min<size_t>(std::lower_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin(),
                                         mesh.faces.size() - 1);
    const Eigen::Vector3i& f = mesh.faces[face];
    const double r1 = std::sqrt(uniform(*rng)), r2 = uniform(*rng);
    points.push_back((1 - r1) * mesh.vertices[f[0]].cast<double>() + r1 * (1 - r2) * mesh.vertices[f[1]].cast<double>() +
                     r1 * r2 * mesh.vertices[f[2]].cast<double>());
  }
  return points;
}

// Reference samples in a uniform grid of cell size cap_mm, so that "is a sample within cap_mm" looks at 27 cells.
class SurfaceDistance {
 public:
  SurfaceDistance(const TriangleMesh& mesh, double cap_mm, const SymmetryDetectionOptions& options)
      : cap_(cap_mm), rng_(options.seed) {
    GP_CHECK(cap_mm > 0) << "symmetry tolerance must be > 0 mm, got " << cap_mm;
    reference_ = SampleSurface(mesh, options.reference_samples, &rng_);
    query_ = SampleSurface(mesh, options.query_samples, &rng_);
    for (size_t i = 0; i < reference_.size(); ++i) cells_[Key(Cell(reference_[i]))].push_back(static_cast<int>(i));
  }

  const std::vector<Eigen::Vector3d>& reference() const { return reference_; }

  // max over the query samples q of min over the reference samples of |T q - r|, in both directions, capped.
  double Deviation(const Eigen::Matrix4d& T) const {
    const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = T.topRightCorner<3, 1>();
    const Eigen::Matrix3d R_inv = R.transpose();
    const Eigen::Vector3d t_inv = -R_inv * t;
    double worst = 0;
    for (const Eigen::Vector3d& q : query_) {
      worst = std::max(worst, Nearest(R * q + t));
      if (worst >= cap_) return cap_;
      worst = std::max(worst, Nearest(R_inv * q + t_inv));
      if (worst >= cap_) return cap_;
    }
    return worst;
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3d& p) const {
    return Eigen::Vector3i(static_cast<int>(std::floor(p.x() / cap_)), static_cast<int>(std::floor(p.y() / cap_)),
                           static_cast<int>(std::floor(p.z() / cap_)));
  }
  static int64_t Key(const Eigen::Vector3i& c) {
    return (static_cast<int64_t>(c.x()) * 73856093) ^ (static_cast<int64_t>(c.y()) * 19349663) ^
           (static_cast<int64_t>(c.z()) * 83492791);
  }
  double Nearest(const Eigen::Vector3d& p) const {
    const Eigen::Vector3i c = Cell(p);
    double best_sq = cap_ * cap_;
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = cells_.find(Key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (int i : it->second) best_sq = std::min(best_sq, (reference_[i] - p).squaredNorm());
        }
      }
    }
    return std::sqrt(best_sq);
  }

  double cap_;
  std::mt19937 rng_;
  std::vector<Eigen::Vector3d> reference_, query_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

Eigen::Matrix4d RotationAbout(const Eigen::Vector3d& axis, const Eigen::Vector3d& centre, double angle_rad) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d R = Eigen::AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = centre - R * centre;
  return T;
}

bool SameTransform(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  const Eigen::Matrix3d relative = a.topLeftCorner<3, 3>().transpose() * b.topLeftCorner<3, 3>();
  const double cos_angle = std::clamp((relative.trace() - 1) / 2, -1.0, 1.0);
  return std::acos(cos_angle) < 1e-2 && (a.topRightCorner<3, 1>() - b.topRightCorner<3, 1>()).norm() < 1.0;
}

// A proper rotation that fixes `axis` is a rotation about it.
bool RotatesAbout(const Eigen::Matrix3d& R, const Eigen::Vector3d& axis) { return (R * axis - axis).norm() < 2e-2; }

}  // namespace

double SymmetryDeviationMm(const TriangleMesh& mesh, const Eigen::Matrix4d& object_from_object, double cap_mm,
                           const SymmetryDetectionOptions& options) {
  options.Check();
  mesh.Check();
  return SurfaceDistance(mesh, cap_mm, options).Deviation(object_from_object);
}

ModelInfo DetectSymmetries(const TriangleMesh& mesh, double diameter_mm, const SymmetryDetectionOptions& options,
                           SymmetryDetectionReport* report) {
  options.Check();
  mesh.Check();
  GP_CHECK(diameter_mm > 0 && std::isfinite(diameter_mm))
      << "symmetry detection of '" << mesh.source_path << "': diameter must be > 0 mm, got " << diameter_mm;
  const double epsilon = std::max(options.tolerance_mm, options.tolerance_diameter_fraction * diameter_mm);
  const SurfaceDistance distance(mesh, epsilon, options);
  SymmetryDetectionReport local;
  local.tolerance_mm = epsilon;

  // Centre and principal axes of the surface samples.
  const std::vector<Eigen::Vector3d>& points = distance.reference();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) centre += p;
  centre /= static_cast<double>(points.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : points) covariance += (p - centre) * (p - centre).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
  local.centre = centre;

  std::vector<Eigen::Vector3d> axes;
  const auto add_axis = [&](const Eigen::Vector3d& candidate) {
    for (const Eigen::Vector3d& axis : axes) {
      if (std::abs(axis.dot(candidate)) > std::cos(5.0 * M_PI / 180.0)) return;
    }
    axes.push_back(candidate.normalized());
  };
  for (int i = 0; i < 3; ++i) add_axis(Eigen::Vector3d::Unit(i));
  for (int i = 0; i < 3; ++i) add_axis(eigen.eigenvectors().col(i));
  local.axes_tested = static_cast<int>(axes.size());

  const auto passes = [&](const Eigen::Matrix4d& T) {
    ++local.transforms_tested;
    return distance.Deviation(T) < epsilon;
  };
  ModelInfo out;
  std::vector<Eigen::Matrix4d> generators;
  for (const Eigen::Vector3d& axis : axes) {
    // Rotations about an axis within 10° of a continuous one are that symmetry again, up to the tolerance.
    if (std::any_of(out.symmetries_continuous.begin(), out.symmetries_continuous.end(), [&](const ContinuousSymmetry& c) {
          return std::abs(c.axis.dot(axis)) > std::cos(10.0 * M_PI / 180.0);
        })) {
      continue;
    }
    bool continuous = out.symmetries_continuous.empty();  // one continuous axis at most (a sphere keeps the first)
    for (int k = 1; continuous && k < options.continuous_steps; ++k) {
      continuous = passes(RotationAbout(axis, centre, 2 * M_PI * k / options.continuous_steps));
    }
    if (continuous) {
      ContinuousSymmetry symmetry;
      symmetry.axis = axis;
      symmetry.offset = centre;
      out.symmetries_continuous.push_back(symmetry);
      continue;
    }
    // An n-fold symmetry: every rotation by k * 360°/n passes (an approximate shape can pass 30° and fail 60°).
    for (int order = options.max_order; order >= 2; --order) {
      bool cyclic = true;
      for (int k = 1; cyclic && k <= order / 2; ++k) cyclic = passes(RotationAbout(axis, centre, 2 * M_PI * k / order));
      if (cyclic) {
        generators.push_back(RotationAbout(axis, centre, 2 * M_PI / order));
        break;
      }
    }
  }

  // The group the accepted rotations generate (breadth first, capped), then verified element by element.
  std::vector<Eigen::Matrix4d> group = {Eigen::Matrix4d::Identity()};
  constexpr size_t kMaxGroup = 240;
  for (size_t next = 0; next < group.size() && group.size() < kMaxGroup; ++next) {
    for (const Eigen::Matrix4d& g : generators) {
      const Eigen::Matrix4d product = g * group[next];
      if (std::none_of(group.begin(), group.end(), [&](const Eigen::Matrix4d& e) { return SameTransform(e, product); })) {
        group.push_back(product);
      }
    }
  }
  std::vector<Eigen::Matrix4d> kept = {Eigen::Matrix4d::Identity()};
  for (size_t i = 1; i < group.size(); ++i) {
    const Eigen::Matrix4d& element = group[i];
    // Skip an element that is a kept one composed with a rotation about the continuous axis (already covered).
    bool redundant = false;
    for (const ContinuousSymmetry& c : out.symmetries_continuous) {
      for (const Eigen::Matrix4d& k : kept) {
        const Eigen::Matrix3d relative = k.topLeftCorner<3, 3>().transpose() * element.topLeftCorner<3, 3>();
        redundant = redundant || RotatesAbout(relative, c.axis);
      }
    }
    if (redundant || !passes(element)) continue;
    kept.push_back(element);
    out.symmetries_discrete.push_back(element);
  }
  if (report != nullptr) *report = local;
  return out;
}

}  // namespace gigapose
