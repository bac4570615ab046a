#pragma once

// Where patch features and the per-correspondence scale / in-plane predictions come from.
//
// Two implementations:
//   * NetworkBackend (network_backend.h): the trained F_ae, F_ist and regression heads (nn layer);
//   * OracleBackend (oracle_backend.h): features computed from the rendered object-surface coordinates under
//     each patch and ground-truth scale / in-plane angle. It proves the geometric chain (retrieval, RANSAC,
//     recovery) independently of any training and stays in the test suite as its regression test.
//
// Shapes: features are float32 [N, dim, 16, 16] row-major (channel-major per image, patch (row, col)).

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/crop.h"
#include "gigapose/geometry/patch_grid.h"
#include "gigapose/geometry/rigid3.h"

namespace gigapose {

// One 224x224 crop handed to a backend.
struct CropInput {
  cv::Mat rgb;   // 224x224 CV_32FC3, RGB in [0, 1], background (mask 0) and letterbox already black
  cv::Mat mask;  // 224x224 CV_8U, 0/1
  Eigen::Matrix3d crop_from_image = Eigen::Matrix3d::Identity();  // image pixels -> crop pixels (a similarity)
  // The reference's CropResizePad transform when the crop is one (query crop 0, templates); empty for the
  // in-plane rotated query crops and the refiner's shifted render crops.
  std::optional<CropTransform> reference_crop;
  // What a rendered crop shows (templates, the refiner's renders): object coordinates (mm, 0 where empty) and
  // the pose it was rendered at. Empty for a query.
  cv::Mat xyz;
  std::optional<Rigid3d> cam_from_obj;
};

// A 4-channel crop (CV_32FC4: masked RGB in [0, 1], mask 0/1) as a backend's input: rgb = its first 3 channels,
// mask = the 4th as CV_8U; nothing else is set.
CropInput CropInputFromRgba(const cv::Mat& rgba);

// Where patch (row, col) of a 224x224 crop looks: the centre pixel (14 col + 7, 14 row + 7) if `mask` (CV_8U) is
// set there, else the mean of the patch's mask pixels (the oracle's F_ae rule; PoseRefiner locates rendered and
// query patches with it), with the object point there when `xyz` (CV_32FC3) is given. False when the patch has
// no mask pixel.
bool PatchSurfacePoint(const cv::Mat& mask, const cv::Mat* xyz, int row, int col, Eigen::Vector2d* pixel,
                       Eigen::Vector3d* point);

// Geometry of the current query and candidate template, for backends that need it (the oracle).
struct RegressionContext {
  Rigid3d template_cam_from_obj;
  Eigen::Matrix3d template_crop_from_image = Eigen::Matrix3d::Identity();
  CameraIntrinsics template_camera;
  Eigen::Matrix3d query_crop_from_image = Eigen::Matrix3d::Identity();
  CameraIntrinsics query_camera;
};

// The arguments of one Regress call (FeatureBackend::RegressBatch).
struct RegressionJob {
  const float* query_ist = nullptr;     // [IstDim, 16, 16]
  const float* template_ist = nullptr;  // [IstDim, 16, 16]
  std::vector<PatchMatch>* matches = nullptr;
  RegressionContext context;
};

class FeatureBackend {
 public:
  virtual ~FeatureBackend() = default;

  // Identifies the weights (a hash) or "oracle"; a template bank records it and refuses other backends.
  virtual std::string Id() const = 0;
  virtual std::string Description() const = 0;
  virtual int AeDim() const = 0;
  virtual int IstDim() const = 0;
  // In-plane rotated query crops the features were measured with (PoseEstimatorOptions::query_rotations = 0).
  virtual int RecommendedQueryRotations() const { return 1; }
  // Canonical crops of the second pass (PoseEstimatorOptions::canonical_inplane = -1); 0 = none.
  virtual int RecommendedCanonicalInplane() const { return 0; }
  // Whether the coarse improvements (PoseEstimatorOptions::coarse_improvements = -1) are recommended.
  virtual bool RecommendedCoarseImprovements() const { return false; }
  // Angles of the coarse in-plane angle search (PoseEstimatorOptions::angle_search = -1); 0 = off.
  virtual int RecommendedAngleSearch() const { return 0; }
  // Whether the networks run in bfloat16 (PoseEstimatorOptions::similarity_bf16 = -1 follows it).
  virtual bool RunsInBf16() const { return false; }
  // Whether AeFeatures / IstFeatures read CropInput.xyz of rendered crops (the oracle does). When false,
  // onboarding computes object coordinates only at the 16 x 16 patch points the bank keeps.
  virtual bool NeedsObjectCoordinates() const { return true; }

  // F_ae: [N, AeDim, 16, 16], L2-normalised over channels.
  virtual std::vector<float> AeFeatures(const std::vector<CropInput>& crops) = 0;
  // F_ae on a coarser grid: [N, AeDim, grid, grid] (PoseEstimatorOptions::angle_search). Backends without it
  // throw (the default).
  virtual std::vector<float> AeFeaturesOnGrid(const std::vector<CropInput>& crops, int grid);
  // F_ist: [N, IstDim, 16, 16].
  virtual std::vector<float> IstFeatures(const std::vector<CropInput>& crops) = 0;
  // The heads for every match (sets scale, cos, sin), from the query's and the template's F_ist maps
  // ([IstDim, 16, 16] each). The reference's inference path: (cos, sin) is the raw tanh output, not normalised.
  virtual void Regress(const float* query_ist, const float* template_ist, std::vector<PatchMatch>* matches,
                       const RegressionContext& context) = 0;
  // Regress for every job; a backend may run them in one pass (the same predictions). The default calls Regress
  // once per job.
  virtual void RegressBatch(const std::vector<RegressionJob>& jobs);

  // How many tasks RunConcurrently runs side by side (the network backend with NetworkOptions::inter_op: its
  // workers); 1 = one after the other (the default).
  virtual int ConcurrentTasks() const { return 1; }
  // Runs the tasks (which may call this backend) side by side when ConcurrentTasks() > 1, else in order, and
  // returns when all are done; rethrows the first failing task's exception.
  virtual void RunConcurrently(const std::vector<std::function<void()>>& tasks);
};

}  // namespace gigapose
