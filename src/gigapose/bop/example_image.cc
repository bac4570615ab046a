#include "gigapose/bop/example_image.h"

#include <cmath>
#include <cstdio>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/mesh/mesh_io.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {
namespace {

// example[key] as a BOP id: an integer (or an integral number) in [0, 999999].
int IdField(const nlohmann::json& example, const char* key, const std::string& json_path) {
  const nlohmann::json& v = example.at(key);
  const double d = v.is_number() ? v.get<double>() : -1;
  GP_CHECK(v.is_number() && d >= 0 && d <= 999999 && d == std::floor(d))
      << "'" << json_path << "': '" << key << "' must be an integer in [0, 999999], got " << v.dump();
  return static_cast<int>(d);
}

}  // namespace

ExampleImage LoadExampleImage(const std::string& dir) {
  const std::string json_path = JoinPaths(dir, "example.json");
  const nlohmann::json example = ReadJsonFile(json_path);
  ExampleImage out;
  try {
    const int obj_id = IdField(example, "obj_id", json_path), im_id = IdField(example, "im_id", json_path);
    const int gt_id = IdField(example, "gt_id", json_path), scene_id = IdField(example, "scene_id", json_path);
    char stem[64], image_name[64], mask_name[64];
    std::snprintf(stem, sizeof(stem), "obj_%06d", obj_id);
    std::snprintf(image_name, sizeof(image_name), "rgb_%06d.png", im_id);
    std::snprintf(mask_name, sizeof(mask_name), "mask_visib_%06d_%06d.png", im_id, gt_id);
    out.name = "LM-O scene " + std::to_string(scene_id) + " image " + std::to_string(im_id) +
               " " + stem;
    out.mesh_path = JoinPaths(dir, std::string(stem) + ".ply");
    const std::vector<double> K = example.at("cam_K").get<std::vector<double>>();
    const std::vector<double> Rv = example.at("cam_R_m2c").get<std::vector<double>>();
    const std::vector<double> tv = example.at("cam_t_m2c").get<std::vector<double>>();
    GP_CHECK(K.size() == 9 && Rv.size() == 9 && tv.size() == 3)
        << "'" << json_path << "': cam_K / cam_R_m2c / cam_t_m2c must have 9 / 9 / 3 values, got " << K.size() << " / "
        << Rv.size() << " / " << tv.size();
    out.cam_from_obj.rotation << Rv[0], Rv[1], Rv[2], Rv[3], Rv[4], Rv[5], Rv[6], Rv[7], Rv[8];
    out.cam_from_obj.translation = Eigen::Vector3d(tv[0], tv[1], tv[2]);
    GP_CHECK(out.cam_from_obj.rotation.allFinite() && out.cam_from_obj.translation.allFinite())
        << "'" << json_path << "': cam_R_m2c / cam_t_m2c must be finite";
    out.diameter_mm = example.at("model_info").at("diameter").get<double>();
    GP_CHECK(std::isfinite(out.diameter_mm) && out.diameter_mm > 0)
        << "'" << json_path << "': model_info.diameter must be > 0 (mm), got " << out.diameter_mm;
    const std::string image_path = JoinPaths(dir, image_name), mask_path = JoinPaths(dir, mask_name);
    const cv::Mat bgr = cv::imread(image_path, cv::IMREAD_COLOR);
    GP_CHECK(!bgr.empty()) << "cannot read the example image '" << image_path << "'";
    cv::cvtColor(bgr, out.rgb, cv::COLOR_BGR2RGB);
    out.mask = cv::imread(mask_path, cv::IMREAD_GRAYSCALE);
    GP_CHECK(!out.mask.empty()) << "cannot read the example mask '" << mask_path << "'";
    GP_CHECK(out.mask.size() == out.rgb.size()) << "'" << mask_path << "' and '" << image_path << "' differ in size";
    out.camera = CameraIntrinsics(K[0], K[4], K[2], K[5], out.rgb.cols, out.rgb.rows);
    try {
      out.camera.Check();
    } catch (const Error& e) {
      GP_THROW() << "'" << json_path << "': cam_K: " << e.what();
    }
  } catch (const nlohmann::json::exception& e) {
    GP_THROW() << "'" << json_path << "': " << e.what();
  }
  MeshLoadOptions load;
  load.units = MeshUnits::kMillimetres;  // BOP models are in mm
  out.mesh = LoadMesh(out.mesh_path, load);
  return out;
}

}  // namespace gigapose
