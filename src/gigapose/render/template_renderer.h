#pragma once

// GigaPose template rendering (docs/REFERENCE.md §2): the 162 level-1 viewpoints at 400 mm,
// K_T = [[572.4114, 0, 320], [0, 573.57043, 240], [0, 0, 1]], 640x480, flat (ambient-only) lighting on a
// black transparent background, as the reference's render_bop_templates.py + Panda3D.
//
// On disk (SaveTemplates / LoadTemplates), a directory with:
//   {view:06d}.png        RGBA uint8, RGB + alpha = mask * 255
//   {view:06d}_depth.png  uint16, camera z in mm (rounded, 0 = background), as bop_toolkit save_depth
//   poses.json            {"format": "gigapose-templates-v1", "level", "distance_mm", "num_views",
//                          "width", "height", "K" (row-major 3x3), "mesh",
//                          "views": [{"view", "R" (cam_from_obj, row-major 3x3), "t" (mm)}]}
//   crops/{view:06d}.png + crops.json   (optional) the 224x224 CropTemplate crops and their M_T
// The directory is written under a temporary name and renamed at the end, so a failed run leaves
// nothing that looks complete.

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/crop.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/mesh/triangle_mesh.h"
#include "gigapose/render/renderer.h"

namespace gigapose {

struct TemplateRenderOptions {
  int level = 1;                                      // template_config.level_templates: 1 -> 162 views
  double distance_mm = 400.0;                         // render_bop_templates.py: obj_poses translation x 0.4
  CameraIntrinsics camera = TemplateCamera();         // K_T, 640x480 (render_bop_templates.py l.45-51)
  Lighting lighting = Lighting::kFlat;                // Panda3D ambient light (1,1,1,1) only
  Eigen::Vector3f background_color = Eigen::Vector3f::Zero();  // black (and alpha 0)
  EglOptions egl;                                     // EGL platform/device for the renderer
  void Check() const;
};

struct TemplateView {
  cv::Mat rgba;          // H x W CV_8UC4, RGB order, alpha = mask * 255
  cv::Mat depth;         // H x W CV_32F, camera z in mm, 0 = background
  Rigid3d cam_from_obj;  // mm; TemplatePoses(level, distance_mm)[view]
};

struct TemplateSet {
  int level = 1;
  double distance_mm = 400.0;
  CameraIntrinsics camera;  // K_T with width/height
  std::string mesh_path;    // for poses.json (may be empty)
  std::vector<TemplateView> views;
};

// Called after each rendered view with (views done, total views).
using TemplateProgress = std::function<void(int done, int total)>;

// Renders every template view of `mesh` (mm, object frame). Throws on a bad mesh or no EGL.
TemplateSet RenderTemplates(const TriangleMesh& mesh, const TemplateRenderOptions& options = TemplateRenderOptions(),
                            const TemplateProgress& progress = TemplateProgress());

// Called with each rendered view (view index, the view); the view's images are its own (it may keep them).
using TemplateViewConsumer = std::function<void(int view_index, TemplateView&& view)>;

// RenderTemplates without keeping the views: each view goes to `consume` as soon as it is rendered (the same
// images as RenderTemplates gives; onboarding crops each view at once instead of holding 162 x 2.4 MB).
// Returns the set's description with `views` empty.
TemplateSet RenderTemplateViews(const TriangleMesh& mesh, const TemplateRenderOptions& options,
                                const TemplateViewConsumer& consume);

struct TemplateCrop {
  cv::Mat rgba;             // target x target CV_8UC4
  CropTransform transform;  // M_T = transform.crop_from_image, box = tight alpha box
};

// The reference's test-time template crop (TemplateSet.__getitem__): box = PIL getbbox of the RGBA
// (tight box of alpha > 0; the full image, with a warning, when empty), then CropResizePad (nearest).
TemplateCrop CropTemplate(const cv::Mat& rgba, int target_size = 224);

// CropTemplate's transform alone (the tight alpha box of the CV_8UC4 `rgba`; the full image when it is empty).
CropTransform TemplateCropTransform(const cv::Mat& rgba, int target_size = 224);

// Where every crop pixel comes from: target x target CV_32S holding the linear index y * W + x of its source pixel
// in a W x H image (`image_size`), -1 where ApplyCropResizePad writes 0 (letterbox padding, reads outside the
// image). For any W x H image I, ApplyCropResizePad(I, transform) equals I gathered at these indices (0 at -1):
// the crop is separable, so this costs 2 x target index computations instead of ApplyCropResizePad's per pixel,
// and it gives the crop-only pixels of a per-pixel computation (onboarding's object coordinates) without
// computing the full image.
cv::Mat CropSourceIndex(const CropTransform& transform, const cv::Size& image_size);

// `image` (any type) at the pixels `source` (CropSourceIndex of its size) names; 0 where source is -1.
cv::Mat GatherPixels(const cv::Mat& image, const cv::Mat& source);

struct TemplateSaveOptions {
  bool crops = false;      // also write crops/ and crops.json
  bool overwrite = false;  // replace an existing non-empty directory (only after the new one is complete)
};

// Writes the template directory (layout above). Throws if `dir` exists and is not empty (unless
// overwrite), or on any write error (then nothing is left at `dir` besides what was there).
void SaveTemplates(const std::string& dir, const TemplateSet& templates,
                   const TemplateSaveOptions& options = TemplateSaveOptions());

// Reads a directory written by SaveTemplates (throws naming the file on a missing/corrupt entry).
TemplateSet LoadTemplates(const std::string& dir);

// A PNG grid of template crops (CV_8UC4 RGBA, any size; composited over dark grey), each cell
// `cell_size` px with its view index written in the corner, `columns` per row.
void WriteContactSheet(const std::string& path, const std::vector<cv::Mat>& crops_rgba, int cell_size = 128,
                       int columns = 18);

}  // namespace gigapose
