#pragma once

// BOP pose-error functions, exactly as bop_toolkit_lib/pose_error.py, misc.py and visibility.py
// (docs/REFERENCE.md §12.2-§12.3, testdata/bop_metrics/README.md "Gotchas").
// Poses are cam_from_obj: x_cam = R x_model + t (t in mm). Points: 3xN model vertices (mm).
// K: 3x3 intrinsics (px). Depth maps: CV_32F, mm along the optical axis, 0 = no depth.

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/mesh/model_info.h"

namespace gigapose {

// One symmetry transformation (object_from_object; t in mm).
struct SymmetryTransform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

// misc.get_symmetry_transformations: identity + declared discrete symmetries, combined with
// ceil(pi / max_sym_disc_step) steps of every continuous symmetry (outer loop discrete, inner
// continuous: R = Rc Rd, t = Rc td + tc, tc = -Rc offset + offset).
std::vector<SymmetryTransform> GetSymmetryTransformations(const ModelInfo& info, double max_sym_disc_step = 0.01);

// The BOP19 threshold list np.arange(start, stop, step) computed as numpy does: start + k * step,
// k = 0 .. ceil((stop - start) / step) - 1. BopArange(0.05, 0.51, 0.05) = {0.05, 0.1, 0.15000000000000002, ...}.
std::vector<double> BopArange(double start, double stop, double step);

// Points transformed / projected (3xN -> 3xN, 2xN px), as misc.transform_pts_Rt / project_pts.
Eigen::Matrix3Xd TransformPoints(const Eigen::Matrix3Xd& points, const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
Eigen::Matrix2Xd ProjectPoints(const Eigen::Matrix3Xd& points, const Eigen::Matrix3d& K, const Eigen::Matrix3d& R,
                               const Eigen::Vector3d& t);

// MSSD (mm): min over syms of max_i |est(x_i) - gt_sym(x_i)|.
double Mssd(const Eigen::Matrix3d& R_est, const Eigen::Vector3d& t_est, const Eigen::Matrix3d& R_gt,
            const Eigen::Vector3d& t_gt, const Eigen::Matrix3Xd& points, const std::vector<SymmetryTransform>& syms);
// MSPD (px, raw: NOT scaled by 640 / width).
double Mspd(const Eigen::Matrix3d& R_est, const Eigen::Vector3d& t_est, const Eigen::Matrix3d& R_gt,
            const Eigen::Vector3d& t_gt, const Eigen::Matrix3d& K, const Eigen::Matrix3Xd& points,
            const std::vector<SymmetryTransform>& syms);
// ADD (mm): mean distance of corresponding points.
double Add(const Eigen::Matrix3d& R_est, const Eigen::Vector3d& t_est, const Eigen::Matrix3d& R_gt,
           const Eigen::Vector3d& t_gt, const Eigen::Matrix3Xd& points);
// ADI / ADD-S (mm): for every GT-posed point the nearest est-posed point, then the mean.
double Adi(const Eigen::Matrix3d& R_est, const Eigen::Vector3d& t_est, const Eigen::Matrix3d& R_gt,
           const Eigen::Vector3d& t_gt, const Eigen::Matrix3Xd& points);
// RE (degrees): acos(clip((trace(R_est inv(R_gt)) - 1) / 2, -1, 1)); inv(R_gt), not the transpose.
double RotationErrorDeg(const Eigen::Matrix3d& R_est, const Eigen::Matrix3d& R_gt);
// TE (mm): |t_gt - t_est|.
double TranslationError(const Eigen::Vector3d& t_est, const Eigen::Vector3d& t_gt);
// proj (px): mean projection distance, no symmetries.
double ProjectionError(const Eigen::Matrix3d& R_est, const Eigen::Vector3d& t_est, const Eigen::Matrix3d& R_gt,
                       const Eigen::Vector3d& t_gt, const Eigen::Matrix3d& K, const Eigen::Matrix3Xd& points);

// misc.overlapping_sphere_projections(radius, p1, p2) (false when either z is 0).
bool OverlappingSphereProjections(double radius, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2);
// The MSSD/ADD/ADI gate of eval_calc_errors.py: |t_est - t_gt| < diameter.
bool SpheresOverlap(const Eigen::Vector3d& t_est, const Eigen::Vector3d& t_gt, double diameter);

// misc.depth_im_to_dist_im_fast: distance to the camera centre (CV_64F) with integer pixel x, y:
// X = ((x - cx) * d) * (1 / fx), dist = sqrt(X^2 + Y^2 + d^2).
cv::Mat DepthToDistance(const cv::Mat& depth_mm, const Eigen::Matrix3d& K);

enum class VsdCost { kStep, kTlinear };

struct VsdOptions {
  double delta = 15.0;  // mm, misalignment tolerance (eval_bop19_pose.py: 15, itodd 5)
  std::vector<double> taus = BopArange(0.05, 0.51, 0.05);  // eval_bop19_pose.py vsd_taus
  bool normalized_by_diameter = true;  // BOP19 (taus are fractions of the diameter)
  VsdCost cost = VsdCost::kStep;       // BOP19 "step"
  void Check() const;
};

struct VsdReport {
  std::vector<double> errors;  // one per tau
  int count_valid_test = 0, count_render_gt = 0, count_render_est = 0;
  int count_visib_gt = 0, count_visib_est = 0, count_inter = 0, count_union = 0;
  std::vector<int> count_dist_ge_tau;  // step cost only
};

// pose_error.vsd with "bop19" visibility on given depth maps (all CV_32F mm, same size):
// depth_test the scene, depth_est / depth_gt the model rendered at the estimated / GT pose with K.
VsdReport Vsd(const cv::Mat& depth_test, const cv::Mat& depth_est, const cv::Mat& depth_gt, const Eigen::Matrix3d& K,
              double diameter, const VsdOptions& options = VsdOptions());
// The same on distance maps (CV_64F, DepthToDistance), so that the test and GT maps can be reused.
VsdReport VsdFromDistances(const cv::Mat& dist_test, const cv::Mat& dist_est, const cv::Mat& dist_gt, double diameter,
                           const VsdOptions& options = VsdOptions());

// BOP pose errors of an estimate: MSSD (mm and / diameter), MSPD (px, as measured in this image), minimum over
// `symmetries` (identity only when empty), rotation error (deg) and translation error (mm) against the GT itself.
struct PoseErrors {
  double mssd_mm = 0, mssd_rel = 0, mspd_px = 0, rotation_error_deg = 0, translation_error_mm = 0;
};
PoseErrors ComputePoseErrors(const Rigid3d& estimate, const Rigid3d& ground_truth, const Eigen::Matrix3Xd& points,
                             double diameter_mm, const CameraIntrinsics& camera,
                             const std::vector<SymmetryTransform>& symmetries = {});


}  // namespace gigapose
