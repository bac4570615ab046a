// Fuzz target: the example reader of the model card (bop/example_image.h LoadExampleImage) on example.json.
// The input is written as <dir>/example.json beside a tiny RGB image, mask and mesh named for the ids of
// examples/lmo_obj5 (im_id 3, gt_id 1, obj_id 5), so that a mutated file reaches every field. An example that is
// returned must be usable: a camera that passes CameraIntrinsics::Check, a positive finite diameter, a finite
// pose, an image and a mask of one size.

#include <cmath>
#include <cstddef>
#include <cstdint>

#include <opencv2/imgcodecs.hpp>

#include "fuzz_common.h"
#include "gigapose/mesh/ply_io.h"
#include "gigapose/bop/example_image.h"

using namespace gigapose;

namespace {

const std::string& ExampleDir() {
  static const std::string dir = [] {
    const std::string d = fuzz::ScratchDir() + "/example";
    CreateDirs(d);
    cv::Mat rgb(6, 8, CV_8UC3, cv::Scalar(10, 20, 30)), mask = cv::Mat::zeros(6, 8, CV_8U);
    mask(cv::Rect(2, 2, 3, 3)).setTo(255);
    if (!cv::imwrite(d + "/rgb_000003.png", rgb) || !cv::imwrite(d + "/mask_visib_000003_000001.png", mask)) {
      fuzz::Fail("cannot write the example images");
    }
    TriangleMesh mesh;
    mesh.vertices = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}, {0, 0, 10}};
    mesh.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
    WritePly(d + "/obj_000005.ply", mesh, /*binary=*/true);
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool quiet = (fuzz::QuietLogs(), true);
  (void)quiet;
  const std::string& dir = ExampleDir();
  fuzz::WriteInput("example/example.json", data, size);
  fuzz::ExpectCleanError(dir, [&] {
    const ExampleImage example = LoadExampleImage(dir);
    try {
      example.camera.Check();
    } catch (const Error& e) {
      fuzz::Fail(std::string("an example with a bad camera was returned: ") + e.what());
    }
    if (!(std::isfinite(example.diameter_mm) && example.diameter_mm > 0)) {
      fuzz::Fail("an example with diameter " + std::to_string(example.diameter_mm) + " was returned");
    }
    if (!example.cam_from_obj.rotation.allFinite() || !example.cam_from_obj.translation.allFinite()) {
      fuzz::Fail("an example with a non-finite pose was returned");
    }
    if (example.rgb.empty() || example.rgb.size() != example.mask.size()) fuzz::Fail("image / mask size mismatch");
  });
  return 0;
}
