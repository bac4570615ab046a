#pragma once

// Test and benchmark helper (header-only): queries of the shipped example object (examples/lmo_obj5) with their
// GT masks as detections: its real LM-O image, then synthetic scenes of it (render/synthetic_scene.h, default
// options: random rotation, distance and intrinsics, shaded light, noise background).

#include <vector>

#include <opencv2/core.hpp>

#include "gigapose/bop/example_image.h"
#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/render/synthetic_scene.h"

namespace gigapose::testing {

struct ExampleQuery {
  cv::Mat rgb;               // H x W CV_8UC3
  Detection detection;       // the GT (visible) mask
  CameraIntrinsics camera;
  Rigid3d cam_from_obj;      // ground truth (mm)
};

// The real image, then the scenes of seeds 1 .. num_seeds whose object is visible (a seed whose mask is empty is
// left out).
inline std::vector<ExampleQuery> ExampleQueries(const ExampleImage& example, unsigned num_seeds) {
  std::vector<ExampleQuery> queries;
  queries.push_back({example.rgb, Detection{example.mask, std::nullopt}, example.camera, example.cam_from_obj});
  for (unsigned seed = 1; seed <= num_seeds; ++seed) {
    const SyntheticScene scene = RenderSyntheticScene(example.mesh, example.diameter_mm, SyntheticSceneOptions(), seed);
    if (cv::countNonZero(scene.mask) == 0) continue;
    queries.push_back({scene.rgb, Detection{scene.mask, std::nullopt}, scene.camera, scene.cam_from_obj});
  }
  return queries;
}

}  // namespace gigapose::testing
