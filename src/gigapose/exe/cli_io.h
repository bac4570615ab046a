#pragma once

// Input parsing shared by the subcommands: cameras, boxes, flags (images and masks: image/image_io.h). Every function throws
// gigapose::Error naming the file or the text and the bad value.

#include <string>

#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/image/image_io.h"  // ReadImageRgb, ReadMask (image files live in image/)
#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/util/option_registry.h"

namespace CLI {
class App;
}

namespace gigapose {

// A camera given as
//   "fx,fy,cx,cy"                          plain numbers (px);
//   "camera.json"                          a BOP camera.json ({fx, fy, cx, cy, width, height});
//   "scene_camera.json:IM_ID"              one entry of a BOP scene_camera.json ({"cam_K": [9 values], ...});
//   "scene_camera.json"                    the same when the file has exactly one entry;
//   "example.json"                         any JSON object with "cam_K" (9 values, row-major).
// `width`/`height` (the image size, if known) are stored in the result. Checks it (positive focal lengths).
CameraIntrinsics ParseCamera(const std::string& spec, int width = 0, int height = 0);

// "x,y,w,h" (pixels, COCO/BOP xywh) -> values; throws on malformed text or non-positive size.
cv::Rect2d ParseBoxXywh(const std::string& text);

// The precision flags of every command that runs the networks: --bf16 and --force-fp32 (a weight file may
// record bf16 as its measured precision; gigapose_networks.h), bound to `network`, which must outlive parsing.
void AddPrecisionFlags(CLI::App* app, NetworkOptions* network);

// Every entry of `registry` whose name starts with one of `prefixes` (all when empty) as a flag
// `--<name> VALUE`, the help ending with the current value as the default; with `dashed_aliases`, also as
// `--<name with '-' for '_'>` (eval-model's spelling: --angle-search-grid = --angle_search_grid), and a dotted
// name as its last part's dashed spelling (--refine-translation = --ransac.refine_translation). A bool entry's
// value may be left out (`--refine-translation` = `--refine-translation true`). The registry (and its fields)
// must outlive parsing; a bad value is an error naming the flag.
void AddRegistryFlags(CLI::App* app, OptionRegistry* registry, const std::vector<std::string>& prefixes = {},
                      bool dashed_aliases = false);

}  // namespace gigapose
