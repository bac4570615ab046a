#pragma once

// Reading a BOP dataset folder (docs/REFERENCE.md §11.1, bop_toolkit docs/bop_datasets_format.md):
//
//   DATASET/ camera.json  test_targets_bop19.json
//            models/ models_eval/   models_info.json, obj_{obj_id:06d}.ply
//            <split>/{scene_id:06d}/ scene_camera.json scene_gt.json scene_gt_info.json
//                                    rgb|gray/{im_id:06d}.png|jpg  depth/{im_id:06d}.png|tif
//                                    mask[_visib]/{im_id:06d}_{gt_id:06d}.png
//
// Poses are cam_from_obj (BOP cam_R_m2c row-major, cam_t_m2c in mm). Depth in mm = raw u16 x depth_scale
// (float32 arithmetic, as bop_toolkit inout.load_depth followed by `depth *= depth_scale`).
// Scene files are read lazily on first use and cached; a BopDataset is not thread-safe.

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>
#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/mesh/model_info.h"

namespace gigapose {

// camera.json: the sensor of the dataset (per-image scene_camera values are authoritative).
struct BopCameraInfo {
  int width = 0, height = 0;  // px
  double fx = 0, fy = 0, cx = 0, cy = 0;  // px
  double depth_scale = 1.0;  // mm per raw depth unit
};

// One scene_camera.json entry.
struct BopImageCamera {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  // px
  double depth_scale = 1.0;                          // mm per raw depth unit
  bool has_world_from_cam = false;
  Eigen::Matrix3d cam_R_w2c = Eigen::Matrix3d::Identity();
  Eigen::Vector3d cam_t_w2c = Eigen::Vector3d::Zero();  // mm
};

// One scene_gt.json instance (index in the list = gt_id).
struct BopGtInstance {
  int obj_id = 0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam_from_obj rotation (cam_R_m2c)
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      // cam_from_obj translation (cam_t_m2c), mm
};

// One scene_gt_info.json entry (aligned with scene_gt). Missing fields keep their defaults.
struct BopGtInfo {
  double visib_fract = -1;
  Eigen::Vector4i bbox_obj = Eigen::Vector4i(-1, -1, -1, -1);    // x, y, w, h (px)
  Eigen::Vector4i bbox_visib = Eigen::Vector4i(-1, -1, -1, -1);  // x, y, w, h (px)
  int px_count_all = -1, px_count_valid = -1, px_count_visib = -1;
};

// One test_targets_bop19.json entry.
struct BopTarget {
  int scene_id = 0, im_id = 0, obj_id = 0;
  int inst_count = 1;
};

struct BopDatasetOptions {
  std::string split = "test";     // split folder name under the dataset root (e.g. test, test_primesense, val)
  std::string split_dir;          // if set, the scenes folder itself (overrides root/split)
  std::string models_dir;         // if set, overrides root/models
  std::string models_eval_dir;    // if set, overrides root/models_eval (falls back to models/ if absent)
  void Check() const;
};

class BopDataset {
 public:
  // Throws if `root` (or the split folder) does not exist.
  explicit BopDataset(const std::string& root, const BopDatasetOptions& options = BopDatasetOptions());

  const std::string& Root() const { return root_; }
  const std::string& SplitDir() const { return split_dir_; }
  std::string SceneDir(int scene_id) const;
  // Scene ids: the numeric folder names of the split folder, sorted.
  std::vector<int> SceneIds() const;

  // camera.json at the root; throws if absent or malformed.
  BopCameraInfo CameraInfo() const;
  bool HasCameraInfo() const;

  const std::map<int, BopImageCamera>& SceneCamera(int scene_id) const;
  const std::map<int, std::vector<BopGtInstance>>& SceneGt(int scene_id) const;
  const std::map<int, std::vector<BopGtInfo>>& SceneGtInfo(int scene_id) const;
  // Convenience: one image's entry; throws naming the file if the image is missing.
  const BopImageCamera& ImageCamera(int scene_id, int im_id) const;
  const std::vector<BopGtInstance>& ImageGt(int scene_id, int im_id) const;
  const std::vector<BopGtInfo>& ImageGtInfo(int scene_id, int im_id) const;

  // models_info.json of models/ (eval = false) or models_eval/ (eval = true; models/ if there is no
  // models_eval/). Throws naming the path if the file is missing.
  const std::map<int, ModelInfo>& ModelsInfo(bool eval) const;
  std::string ModelsDir(bool eval) const;
  std::string ModelPath(int obj_id, bool eval) const;  // <models dir>/obj_{obj_id:06d}.ply

  // test_targets_bop19.json (`path` relative to the root unless absolute; empty = the default name).
  std::vector<BopTarget> ReadTargets(const std::string& path = "") const;

  // Images. RGB: CV_8UC3 in RGB order (gray images are expanded to 3 channels). Depth: CV_32F mm,
  // float32(raw) * float32(depth_scale), 0 = no depth. Mask: CV_8U 0/255 (visib: mask_visib/).
  std::string RgbPath(int scene_id, int im_id) const;  // rgb/ or gray/, .png or .jpg or .tif
  std::string DepthPath(int scene_id, int im_id) const;
  cv::Mat ReadRgb(int scene_id, int im_id) const;
  cv::Mat ReadDepthMm(int scene_id, int im_id) const;
  cv::Mat ReadMask(int scene_id, int im_id, int gt_id, bool visib) const;

 private:
  std::string root_;
  std::string split_dir_;
  BopDatasetOptions options_;
  mutable std::map<int, std::map<int, BopImageCamera>> cameras_;
  mutable std::map<int, std::map<int, std::vector<BopGtInstance>>> gts_;
  mutable std::map<int, std::map<int, std::vector<BopGtInfo>>> gt_infos_;
  mutable std::map<bool, std::map<int, ModelInfo>> models_info_;
};

// Helpers shared with the readers: BOP's 6-digit zero-padded ids.
std::string BopId(int id);
// Reads a 16-bit depth PNG/TIF as float32 mm: float32(raw) * float32(depth_scale).
cv::Mat ReadDepthImageMm(const std::string& path, double depth_scale);
// Reads test_targets_bop19.json; throws naming the file and entry on malformed input.
std::vector<BopTarget> ReadBopTargets(const std::string& path);

// The one reader of BOP's "cam_K" (scene_camera.json entries, example.json, camera files given on the command
// line): entry["cam_K"] as the row-major 3 x 3 intrinsic matrix (px). Throws naming `where` if it is missing or
// is not 9 numbers.
Eigen::Matrix3d ReadCamK(const nlohmann::json& entry, const std::string& where);
// The same as CameraIntrinsics (fx = K(0,0), fy = K(1,1), cx = K(0,2), cy = K(1,2)), the image size from the
// entry's "width" / "height" (non-negative integers) when present, else `width` / `height`. Not checked.
CameraIntrinsics CameraFromCamK(const nlohmann::json& entry, const std::string& where, int width = 0,
                                int height = 0);
// entry["cam_R_m2c"] (9 numbers, row-major) and entry["cam_t_m2c"] (3 numbers, mm) as cam_from_obj (scene_gt.json
// entries, example.json, --gt files). Throws naming `where` if one is missing, of the wrong size or not finite.
Rigid3d ReadBopPose(const nlohmann::json& entry, const std::string& where);
// A camera.json-style object {fx, fy, cx, cy[, width, height]} (px) as CameraIntrinsics, the size as above. Throws
// nlohmann::json::exception when a focal length or the principal point is missing. Not checked.
CameraIntrinsics CameraFromCameraJson(const nlohmann::json& json, const std::string& where, int width = 0,
                                      int height = 0);

}  // namespace gigapose
