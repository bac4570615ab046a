#pragma once

// Headless OpenGL rasteriser for meshes at known poses (templates, training data, oracle features).
//
//   auto renderer = Renderer::Create(RendererOptions{});
//   renderer->AddMesh(5, mesh);                               // upload once (mm, object frame)
//   RenderResult r = renderer->Render({{5, cam_from_obj}}, K); // cam_from_obj in mm, OpenCV camera
//
// Camera: OpenCV pinhole (x right, y down, z forward). A camera point X projects to
// u = fx X/Z + cx, v = fy Y/Z + cy, and pixel (i, j) (column, row) samples the continuous point
// (i + 0.5, j + 0.5) -- the OpenGL / BOP-renderer convention of ../shared/data/README.md. Images
// come back in image row order (row 0 = top).
//
// Appearance per face (triangle_mesh.h): material texture (+ texcoords; v up as in OBJ/PLY) ->
// vertex colours -> material diffuse colour. Lighting FLAT returns that albedo unchanged (the
// reference's Panda3D templates: one ambient light (1,1,1)); SHADED is ambient + Lambert with a
// directional light, for training augmentation. Faces are not culled (two-sided).
//
// Depth is the camera z (mm) of the surface point at the pixel centre, written from the
// interpolated camera-space position into a 32-bit float attachment (not the depth buffer).

#include <memory>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/mesh/triangle_mesh.h"
#include "gigapose/render/egl_context.h"

namespace gigapose {

enum class Lighting {
  kFlat,    // albedo unchanged (reference templates: Panda3D ambient light (1,1,1,1))
  kShaded,  // albedo * (ambient + intensity * max(0, n . -light_direction)), clamped to [0, 1]
};

struct RendererOptions {
  int width = 640;   // default image size (px); a CameraIntrinsics with width/height > 0 overrides it
  int height = 480;
  Lighting lighting = Lighting::kFlat;  // reference templates are flat (render_bop_templates.py, ambient only)
  Eigen::Vector3f light_direction = Eigen::Vector3f(0, 0, 1);  // SHADED: direction the light travels, camera frame
  float light_intensity = 0.7f;  // SHADED: Lambert weight
  float ambient = 0.3f;          // SHADED: ambient weight
  Eigen::Vector3f background_color = Eigen::Vector3f::Zero();  // RGB in [0, 1]; reference: black
  double znear_mm = 10.0;     // clipping planes (camera z, mm)
  double zfar_mm = 10000.0;
  EglOptions egl;             // which EGL platform/device
  // Shader variants per request: a render without xyz / normals (and FLAT) uses a program without those varyings
  // and the normal computation (same colour, depth and ids; ~25 % less llvmpipe time on the 45k-triangle LM-O
  // mesh). Off: one program for every request, as before. RenderTemplates turns it on.
  bool lean_shaders = false;
  void Check() const;
};

// One object instance to draw: an uploaded mesh and its pose.
struct RenderInstance {
  int mesh_id = 0;
  Rigid3d cam_from_obj;  // mm
};

// Which outputs to produce (each costs fill rate and readback; full masks cost one extra render per instance).
// The defaults give rgb, depth, instance_ids and visible_masks; the template path (RenderTemplates) asks for
// rgba + depth only, which skips the instance-id attachment and the RGBA -> RGB conversion.
struct RenderRequest {
  bool instance_masks = true;  // visible_masks (needs instance_ids)
  bool full_masks = false;     // full_masks (each instance rendered alone)
  bool xyz = false;            // object-coordinate map
  bool normals = false;        // camera-frame normal map
  bool rgb = true;             // rgb
  bool rgba = false;           // rgba (RGB + coverage alpha)
  bool instance_ids = true;    // instance_ids (and ForegroundMask)
  void Check() const;
};

struct RenderResult {
  cv::Mat rgb;            // H x W CV_8UC3, RGB; background_color where nothing is drawn (if requested)
  cv::Mat rgba;           // H x W CV_8UC4 (if requested): rgb + alpha 255 where any instance is drawn (exactly
                          // where instance_ids >= 0), 0 elsewhere
  cv::Mat depth;          // H x W CV_32F, camera z in mm, 0 = background
  cv::Mat instance_ids;   // H x W CV_32S (if requested), index into the instances vector of the visible one,
                          // -1 = background
  std::vector<cv::Mat> visible_masks;  // per instance, H x W CV_8U {0, 255}: where it is visible
  std::vector<cv::Mat> full_masks;     // per instance, H x W CV_8U {0, 255}: its silhouette ignoring others
  cv::Mat xyz;            // H x W CV_32FC3 (if requested): object-frame surface point (mm) of the visible
                          // instance, 0 on background
  cv::Mat normals;        // H x W CV_32FC3 (if requested): unit normal in the camera frame, facing the camera
                          // (mesh normals if present, else the face normal), 0 on background
  // Foreground mask (any instance), H x W CV_8U {0, 255}.
  cv::Mat ForegroundMask() const;
};

// Not thread-safe: use one Renderer from one thread at a time (each call makes its EGL context current).
class Renderer {
 public:
  // Creates the EGL context (throws gigapose::Error when no EGL device/context is available).
  static std::unique_ptr<Renderer> Create(const RendererOptions& options = RendererOptions());
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Uploads `mesh` (checked with TriangleMesh::Check) under `id`, replacing any mesh with that id.
  void AddMesh(int id, const TriangleMesh& mesh);
  void RemoveMesh(int id);
  bool HasMesh(int id) const;

  // Renders the instances with intrinsics `camera` (image size camera.width x camera.height when both
  // are > 0, else options.width x options.height). Occlusion between instances is resolved by depth.
  RenderResult Render(const std::vector<RenderInstance>& instances, const CameraIntrinsics& camera,
                      const RenderRequest& request = RenderRequest());

  const RendererOptions& options() const { return options_; }
  void set_lighting(Lighting lighting) { options_.lighting = lighting; }
  const EglContext& context() const { return *context_; }

 private:
  struct Impl;
  explicit Renderer(const RendererOptions& options);
  RendererOptions options_;
  std::unique_ptr<EglContext> context_;
  std::unique_ptr<Impl> impl_;
};

// OpenGL clip_from_cam matrix for OpenCV intrinsics (x right, y down, z forward) and a W x H image with
// pixel (i, j) centred at (i + 0.5, j + 0.5); window y is flipped (row 0 of the image = top), so the
// readback must be flipped vertically.
Eigen::Matrix4d ClipFromCamera(const CameraIntrinsics& camera, int width, int height, double znear, double zfar);

}  // namespace gigapose
