#include "gigapose/bop/example_image.h"

#include <cmath>
#include <cstdio>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/image/image_io.h"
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
    const std::string where = "'" + json_path + "'";
    out.camera = CameraFromCamK(example, where);
    out.cam_from_obj = ReadBopPose(example, where);
    out.diameter_mm = example.at("model_info").at("diameter").get<double>();
    GP_CHECK(std::isfinite(out.diameter_mm) && out.diameter_mm > 0)
        << "'" << json_path << "': model_info.diameter must be > 0 (mm), got " << out.diameter_mm;
    const std::string image_path = JoinPaths(dir, image_name), mask_path = JoinPaths(dir, mask_name);
    out.rgb = ReadImageRgb(image_path);
    out.mask = cv::imread(mask_path, cv::IMREAD_GRAYSCALE);
    GP_CHECK(!out.mask.empty()) << "cannot read the example mask '" << mask_path << "'";
    GP_CHECK(out.mask.size() == out.rgb.size()) << "'" << mask_path << "' and '" << image_path << "' differ in size";
    out.camera.width = out.rgb.cols;
    out.camera.height = out.rgb.rows;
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
