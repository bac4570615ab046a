#pragma once

// One real test image with its GT pose, in the layout of examples/<name>/ (the demo's and eval-model's real image).

#include <string>

#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose {

// A real test image with GT, as examples/<name>/ holds it: example.json (BOP ids, cam_K, cam_R_m2c, cam_t_m2c,
// model_info), rgb_<im_id>.png, mask_visib_<im_id>_<gt_id>.png and obj_<obj_id>.ply (mm).
struct ExampleImage {
  std::string name;          // "LM-O scene 2 image 3 obj_000005"
  std::string mesh_path;
  cv::Mat rgb;               // H x W CV_8UC3 RGB
  cv::Mat mask;              // H x W CV_8U GT visible mask
  CameraIntrinsics camera;
  Rigid3d cam_from_obj;      // GT, mm
  TriangleMesh mesh;         // mm
  double diameter_mm = 0;    // models_info diameter
};
// Throws naming the file when one is missing or malformed.
ExampleImage LoadExampleImage(const std::string& dir);

}  // namespace gigapose
