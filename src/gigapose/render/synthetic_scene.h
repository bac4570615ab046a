#pragma once

// Synthetic query images of one object for tests, benchmarks and (later) training: the mesh rendered at a
// random pose (uniform rotation, so random in-plane rotation; random distance; off-centre position) with
// random intrinsics different from the template camera, on a random background.

#include <random>

#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/render/renderer.h"

namespace gigapose {

struct SyntheticSceneOptions {
  int width = 640, height = 480;
  double fx_min = 500, fx_max = 1100;      // px; fy = fx * U(0.99, 1.01)
  double principal_jitter_px = 15;          // cx, cy = centre +- this
  double object_size_min_px = 90;           // the distance is chosen so that the diameter spans U(min, max) px
  double object_size_max_px = 160;
  double max_offset_px = 60;                // object centre offset from the principal point, each axis U(-x, x)
  Lighting lighting = Lighting::kShaded;
  bool noise_background = true;             // random noise background (else black)
  void Check() const;
};

struct SyntheticScene {
  cv::Mat rgb;          // H x W CV_8UC3 RGB
  cv::Mat mask;         // H x W CV_8U {0, 255}, visible mask
  cv::Mat xyz;          // H x W CV_32FC3 object coordinates (mm), 0 on background
  cv::Mat depth;        // H x W CV_32F mm
  CameraIntrinsics camera;
  Rigid3d cam_from_obj; // ground truth (mm)
};

// Renders one scene of the mesh uploaded to `renderer` under `mesh_id`. `diameter_mm` sets the distance range.
SyntheticScene RenderSyntheticScene(Renderer& renderer, int mesh_id, double diameter_mm,
                                    const SyntheticSceneOptions& options, std::mt19937& rng);
// The same with a renderer of its own (default RendererOptions) holding only `mesh` (mm), and a std::mt19937
// seeded with `seed`: one scene of one object.
SyntheticScene RenderSyntheticScene(const TriangleMesh& mesh, double diameter_mm, const SyntheticSceneOptions& options,
                                    unsigned seed);

}  // namespace gigapose
