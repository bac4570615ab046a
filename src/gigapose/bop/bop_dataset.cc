#include "gigapose/bop/bop_dataset.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <filesystem>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "gigapose/image/image_io.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {
namespace {

int ParseIntKey(const std::string& key, const std::string& path) {
  size_t pos = 0;
  int value = 0;
  try {
    value = std::stoi(key, &pos);
  } catch (const std::exception&) {
    pos = 0;
  }
  GP_CHECK(pos == key.size() && !key.empty()) << "'" << path << "': key '" << key << "' is not an integer image id";
  return value;
}

Eigen::Matrix3d ReadMatrix3(const nlohmann::json& values, const std::string& where, const std::string& what) {
  GP_CHECK(values.is_array() && values.size() == 9)
      << where << ": " << what << " must be 9 numbers (row-major 3x3), got " << values.dump();
  Eigen::Matrix3d m;
  for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = values[i].get<double>();
  return m;
}

Eigen::Vector3d ReadVector3(const nlohmann::json& values, const std::string& where, const std::string& what) {
  GP_CHECK(values.is_array() && values.size() == 3) << where << ": " << what << " must be 3 numbers, got "
                                                    << values.dump();
  return {values[0].get<double>(), values[1].get<double>(), values[2].get<double>()};
}

nlohmann::json ReadObjectJson(const std::string& path) {
  GP_CHECK(FileExists(path)) << "missing BOP file '" << path << "'";
  nlohmann::json json = ReadJsonFile(path);
  GP_CHECK(json.is_object()) << "'" << path << "' must be a JSON object keyed by image id";
  return json;
}

// entry[key] as a non-negative int (an integer, or a number with an integral value), `fallback` when absent.
int OptionalSize(const nlohmann::json& entry, const char* key, int fallback, const std::string& where) {
  if (!entry.is_object() || !entry.contains(key)) return fallback;
  const nlohmann::json& v = entry.at(key);
  const double d = v.is_number() ? v.get<double>() : -1;
  GP_CHECK(v.is_number() && d >= 0 && d <= std::numeric_limits<int>::max() && d == std::floor(d))
      << where << ": '" << key << "' must be a non-negative integer, got " << v.dump();
  return static_cast<int>(d);
}

std::string FirstExisting(const std::vector<std::string>& candidates) {
  for (const std::string& c : candidates)
    if (FileExists(c)) return c;
  return "";
}

}  // namespace

Eigen::Matrix3d ReadCamK(const nlohmann::json& entry, const std::string& where) {
  GP_CHECK(entry.is_object() && entry.contains("cam_K")) << where << ": no cam_K";
  return ReadMatrix3(entry.at("cam_K"), where, "cam_K");
}

CameraIntrinsics CameraFromCamK(const nlohmann::json& entry, const std::string& where, int width, int height) {
  const Eigen::Matrix3d K = ReadCamK(entry, where);
  return CameraIntrinsics(K(0, 0), K(1, 1), K(0, 2), K(1, 2), OptionalSize(entry, "width", width, where),
                          OptionalSize(entry, "height", height, where));
}

Rigid3d ReadBopPose(const nlohmann::json& entry, const std::string& where) {
  GP_CHECK(entry.is_object() && entry.contains("cam_R_m2c") && entry.contains("cam_t_m2c"))
      << where << " has no pose (cam_R_m2c, cam_t_m2c)";
  Rigid3d cam_from_obj;
  cam_from_obj.rotation = ReadMatrix3(entry.at("cam_R_m2c"), where, "cam_R_m2c");
  cam_from_obj.translation = ReadVector3(entry.at("cam_t_m2c"), where, "cam_t_m2c");
  GP_CHECK(cam_from_obj.rotation.allFinite() && cam_from_obj.translation.allFinite())
      << where << ": cam_R_m2c / cam_t_m2c must be finite";
  return cam_from_obj;
}

CameraIntrinsics CameraFromCameraJson(const nlohmann::json& json, const std::string& where, int width, int height) {
  return CameraIntrinsics(json.at("fx"), json.at("fy"), json.at("cx"), json.at("cy"),
                          OptionalSize(json, "width", width, where), OptionalSize(json, "height", height, where));
}

std::string BopId(int id) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%06d", id);
  return buffer;
}

void BopDatasetOptions::Check() const {
  GP_CHECK(!split.empty() || !split_dir.empty()) << "BopDatasetOptions: split or split_dir must be set";
}

BopDataset::BopDataset(const std::string& root, const BopDatasetOptions& options) : root_(root), options_(options) {
  options.Check();
  GP_CHECK(DirExists(root)) << "BOP dataset folder '" << root << "' does not exist";
  split_dir_ = options.split_dir.empty() ? JoinPaths(root, options.split) : options.split_dir;
  GP_CHECK(DirExists(split_dir_)) << "BOP split folder '" << split_dir_ << "' does not exist (dataset '" << root
                                  << "', split '" << options.split << "')";
}

std::string BopDataset::SceneDir(int scene_id) const { return JoinPaths(split_dir_, BopId(scene_id)); }

std::vector<int> BopDataset::SceneIds() const {
  std::vector<int> ids;
  for (const auto& entry : std::filesystem::directory_iterator(split_dir_)) {
    if (!entry.is_directory()) continue;
    const std::string name = entry.path().filename().string();
    if (name.empty() || !std::all_of(name.begin(), name.end(), [](char c) { return c >= '0' && c <= '9'; })) continue;
    ids.push_back(std::stoi(name));
  }
  std::sort(ids.begin(), ids.end());
  return ids;
}

bool BopDataset::HasCameraInfo() const { return FileExists(JoinPaths(root_, "camera.json")); }

BopCameraInfo BopDataset::CameraInfo() const {
  const std::string path = JoinPaths(root_, "camera.json");
  GP_CHECK(FileExists(path)) << "missing BOP camera file '" << path << "'";
  const nlohmann::json json = ReadJsonFile(path);
  BopCameraInfo info;
  try {
    info.width = json.at("width").get<int>();
    info.height = json.at("height").get<int>();
    info.fx = json.at("fx").get<double>();
    info.fy = json.at("fy").get<double>();
    info.cx = json.at("cx").get<double>();
    info.cy = json.at("cy").get<double>();
    if (json.contains("depth_scale")) info.depth_scale = json.at("depth_scale").get<double>();
  } catch (const nlohmann::json::exception& e) {
    GP_THROW() << "'" << path << "': malformed camera.json: " << e.what();
  }
  GP_CHECK(info.width > 0 && info.height > 0) << "'" << path << "': bad image size " << info.width << "x" << info.height;
  return info;
}

const std::map<int, BopImageCamera>& BopDataset::SceneCamera(int scene_id) const {
  auto it = cameras_.find(scene_id);
  if (it != cameras_.end()) return it->second;
  const std::string path = JoinPaths(SceneDir(scene_id), "scene_camera.json");
  const nlohmann::json json = ReadObjectJson(path);
  std::map<int, BopImageCamera> cameras;
  for (const auto& [key, entry] : json.items()) {
    const int im_id = ParseIntKey(key, path);
    BopImageCamera camera;
    try {
      GP_CHECK(entry.contains("cam_K")) << "'" << path << "' image " << im_id
                                        << ": no cam_K (BOP24 cam_model cameras are not supported)";
      camera.K = ReadCamK(entry, "'" + path + "' image " + key);
      if (entry.contains("depth_scale")) camera.depth_scale = entry.at("depth_scale").get<double>();
      if (entry.contains("cam_R_w2c") && entry.contains("cam_t_w2c")) {
        camera.has_world_from_cam = true;
        camera.cam_R_w2c = ReadMatrix3(entry.at("cam_R_w2c"), "'" + path + "'", "image " + key + " cam_R_w2c");
        camera.cam_t_w2c = ReadVector3(entry.at("cam_t_w2c"), "'" + path + "'", "image " + key + " cam_t_w2c");
      }
    } catch (const nlohmann::json::exception& e) {
      GP_THROW() << "'" << path << "' image " << im_id << ": malformed entry: " << e.what();
    }
    cameras[im_id] = camera;
  }
  return cameras_[scene_id] = std::move(cameras);
}

const std::map<int, std::vector<BopGtInstance>>& BopDataset::SceneGt(int scene_id) const {
  auto it = gts_.find(scene_id);
  if (it != gts_.end()) return it->second;
  const std::string path = JoinPaths(SceneDir(scene_id), "scene_gt.json");
  const nlohmann::json json = ReadObjectJson(path);
  std::map<int, std::vector<BopGtInstance>> gts;
  for (const auto& [key, list] : json.items()) {
    const int im_id = ParseIntKey(key, path);
    GP_CHECK(list.is_array()) << "'" << path << "' image " << im_id << ": expected a list of GT instances";
    std::vector<BopGtInstance>& out = gts[im_id];
    for (size_t gt_id = 0; gt_id < list.size(); ++gt_id) {
      const nlohmann::json& entry = list[gt_id];
      const std::string what = "image " + key + " gt " + std::to_string(gt_id);
      BopGtInstance gt;
      try {
        gt.obj_id = entry.at("obj_id").get<int>();
        gt.R = ReadMatrix3(entry.at("cam_R_m2c"), "'" + path + "'", what + " cam_R_m2c");
        gt.t = ReadVector3(entry.at("cam_t_m2c"), "'" + path + "'", what + " cam_t_m2c");
      } catch (const nlohmann::json::exception& e) {
        GP_THROW() << "'" << path << "' " << what << ": malformed entry: " << e.what();
      }
      out.push_back(gt);
    }
  }
  return gts_[scene_id] = std::move(gts);
}

const std::map<int, std::vector<BopGtInfo>>& BopDataset::SceneGtInfo(int scene_id) const {
  auto it = gt_infos_.find(scene_id);
  if (it != gt_infos_.end()) return it->second;
  const std::string path = JoinPaths(SceneDir(scene_id), "scene_gt_info.json");
  const nlohmann::json json = ReadObjectJson(path);
  std::map<int, std::vector<BopGtInfo>> infos;
  auto read_box = [&](const nlohmann::json& v, const std::string& what) {
    GP_CHECK(v.is_array() && v.size() == 4) << "'" << path << "' " << what << " must be [x, y, w, h], got " << v.dump();
    return Eigen::Vector4i(v[0].get<int>(), v[1].get<int>(), v[2].get<int>(), v[3].get<int>());
  };
  for (const auto& [key, list] : json.items()) {
    const int im_id = ParseIntKey(key, path);
    GP_CHECK(list.is_array()) << "'" << path << "' image " << im_id << ": expected a list";
    std::vector<BopGtInfo>& out = infos[im_id];
    for (size_t gt_id = 0; gt_id < list.size(); ++gt_id) {
      const nlohmann::json& entry = list[gt_id];
      const std::string what = "image " + key + " gt " + std::to_string(gt_id);
      BopGtInfo info;
      try {
        if (entry.contains("visib_fract")) info.visib_fract = entry.at("visib_fract").get<double>();
        if (entry.contains("bbox_obj")) info.bbox_obj = read_box(entry.at("bbox_obj"), what + " bbox_obj");
        if (entry.contains("bbox_visib")) info.bbox_visib = read_box(entry.at("bbox_visib"), what + " bbox_visib");
        if (entry.contains("px_count_all")) info.px_count_all = entry.at("px_count_all").get<int>();
        if (entry.contains("px_count_valid")) info.px_count_valid = entry.at("px_count_valid").get<int>();
        if (entry.contains("px_count_visib")) info.px_count_visib = entry.at("px_count_visib").get<int>();
      } catch (const nlohmann::json::exception& e) {
        GP_THROW() << "'" << path << "' " << what << ": malformed entry: " << e.what();
      }
      out.push_back(info);
    }
  }
  return gt_infos_[scene_id] = std::move(infos);
}

const BopImageCamera& BopDataset::ImageCamera(int scene_id, int im_id) const {
  const auto& cameras = SceneCamera(scene_id);
  auto it = cameras.find(im_id);
  GP_CHECK(it != cameras.end()) << "'" << JoinPaths(SceneDir(scene_id), "scene_camera.json") << "' has no image "
                                << im_id;
  return it->second;
}

const std::vector<BopGtInstance>& BopDataset::ImageGt(int scene_id, int im_id) const {
  const auto& gts = SceneGt(scene_id);
  auto it = gts.find(im_id);
  GP_CHECK(it != gts.end()) << "'" << JoinPaths(SceneDir(scene_id), "scene_gt.json") << "' has no image " << im_id;
  return it->second;
}

const std::vector<BopGtInfo>& BopDataset::ImageGtInfo(int scene_id, int im_id) const {
  const auto& infos = SceneGtInfo(scene_id);
  auto it = infos.find(im_id);
  GP_CHECK(it != infos.end()) << "'" << JoinPaths(SceneDir(scene_id), "scene_gt_info.json") << "' has no image "
                              << im_id;
  return it->second;
}

std::string BopDataset::ModelsDir(bool eval) const {
  if (eval) {
    if (!options_.models_eval_dir.empty()) return options_.models_eval_dir;
    const std::string dir = JoinPaths(root_, "models_eval");
    if (DirExists(dir)) return dir;
  }
  return options_.models_dir.empty() ? JoinPaths(root_, "models") : options_.models_dir;
}

std::string BopDataset::ModelPath(int obj_id, bool eval) const {
  return JoinPaths(ModelsDir(eval), "obj_" + BopId(obj_id) + ".ply");
}

const std::map<int, ModelInfo>& BopDataset::ModelsInfo(bool eval) const {
  auto it = models_info_.find(eval);
  if (it != models_info_.end()) return it->second;
  const std::string path = JoinPaths(ModelsDir(eval), "models_info.json");
  GP_CHECK(FileExists(path)) << "missing models_info.json: '" << path << "' does not exist (needed for diameters and "
                             << "symmetries)";
  return models_info_[eval] = ReadModelsInfo(path);
}

std::vector<BopTarget> ReadBopTargets(const std::string& path) {
  GP_CHECK(FileExists(path)) << "missing BOP targets file '" << path << "'";
  const nlohmann::json json = ReadJsonFile(path);
  GP_CHECK(json.is_array()) << "'" << path << "' must be a JSON list of {scene_id, im_id, obj_id, inst_count}";
  std::vector<BopTarget> targets;
  for (size_t i = 0; i < json.size(); ++i) {
    BopTarget t;
    try {
      t.scene_id = json[i].at("scene_id").get<int>();
      t.im_id = json[i].at("im_id").get<int>();
      t.obj_id = json[i].value("obj_id", 0);
      t.inst_count = json[i].value("inst_count", 1);
    } catch (const nlohmann::json::exception& e) {
      GP_THROW() << "'" << path << "' entry " << i << ": malformed target: " << e.what();
    }
    GP_CHECK(t.inst_count >= 0) << "'" << path << "' entry " << i << ": negative inst_count " << t.inst_count;
    targets.push_back(t);
  }
  return targets;
}

std::vector<BopTarget> BopDataset::ReadTargets(const std::string& path) const {
  std::string p = path.empty() ? "test_targets_bop19.json" : path;
  if (!p.empty() && p[0] != '/' && !FileExists(p)) p = JoinPaths(root_, p);
  return ReadBopTargets(p);
}

std::string BopDataset::RgbPath(int scene_id, int im_id) const {
  const std::string scene = SceneDir(scene_id);
  std::vector<std::string> candidates;
  for (const char* folder : {"rgb", "gray"})
    for (const char* ext : {".png", ".jpg", ".tif"})
      candidates.push_back(JoinPaths(JoinPaths(scene, folder), BopId(im_id) + ext));
  const std::string found = FirstExisting(candidates);
  GP_CHECK(!found.empty()) << "no rgb/ or gray/ image for scene " << scene_id << " image " << im_id << " in '" << scene
                           << "'";
  return found;
}

std::string BopDataset::DepthPath(int scene_id, int im_id) const {
  const std::string dir = JoinPaths(SceneDir(scene_id), "depth");
  const std::string found =
      FirstExisting({JoinPaths(dir, BopId(im_id) + ".png"), JoinPaths(dir, BopId(im_id) + ".tif")});
  GP_CHECK(!found.empty()) << "no depth image for scene " << scene_id << " image " << im_id << " in '" << dir << "'";
  return found;
}

cv::Mat BopDataset::ReadRgb(int scene_id, int im_id) const { return ReadImageRgb(RgbPath(scene_id, im_id)); }

cv::Mat ReadDepthImageMm(const std::string& path, double depth_scale) {
  cv::Mat raw = cv::imread(path, cv::IMREAD_ANYDEPTH);
  GP_CHECK(!raw.empty()) << "cannot read depth image '" << path << "'";
  GP_CHECK(raw.channels() == 1) << "depth image '" << path << "' has " << raw.channels() << " channels, expected 1";
  cv::Mat depth(raw.size(), CV_32F);
  const float scale = static_cast<float>(depth_scale);
  for (int y = 0; y < raw.rows; ++y) {
    float* out = depth.ptr<float>(y);
    for (int x = 0; x < raw.cols; ++x) {
      float v = 0;
      switch (raw.depth()) {
        case CV_16U: v = static_cast<float>(raw.at<uint16_t>(y, x)); break;
        case CV_8U: v = static_cast<float>(raw.at<uint8_t>(y, x)); break;
        case CV_32F: v = raw.at<float>(y, x); break;
        default: GP_THROW() << "depth image '" << path << "' has an unsupported pixel type " << raw.type();
      }
      out[x] = v * scale;
    }
  }
  return depth;
}

cv::Mat BopDataset::ReadDepthMm(int scene_id, int im_id) const {
  return ReadDepthImageMm(DepthPath(scene_id, im_id), ImageCamera(scene_id, im_id).depth_scale);
}

cv::Mat BopDataset::ReadMask(int scene_id, int im_id, int gt_id, bool visib) const {
  const std::string path = JoinPaths(JoinPaths(SceneDir(scene_id), visib ? "mask_visib" : "mask"),
                                     BopId(im_id) + "_" + BopId(gt_id) + ".png");
  GP_CHECK(FileExists(path)) << "missing mask '" << path << "'";
  cv::Mat mask = cv::imread(path, cv::IMREAD_GRAYSCALE);
  GP_CHECK(!mask.empty()) << "cannot read mask '" << path << "'";
  return mask;
}

}  // namespace gigapose
