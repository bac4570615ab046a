#pragma once

// Onboarding (paper §3.1, docs/REFERENCE.md §2 and §6.4): render the templates of a mesh, crop them
// to 224 (M_T), run F_ae and F_ist, and collect everything in a TemplateBank.

#include <functional>
#include <string>

#include "gigapose/mesh/triangle_mesh.h"
#include "gigapose/pipeline/feature_backend.h"
#include "gigapose/pipeline/template_bank.h"
#include "gigapose/render/template_renderer.h"

namespace gigapose {

struct OnboardingOptions {
  TemplateRenderOptions render;  // level 1 (162 views), 400 mm, K_T, 640x480, flat light (reference defaults)
  int batch_size = 16;           // crops per feature-extraction call (rendered, encoded, then dropped)
  bool keep_crop_png = true;     // store the RGB crops in the bank (visualisation)
  // Render and crop the next batch on a second thread while the networks encode this one (the same bank; the
  // report's stage times then overlap and add up to more than total_seconds).
  bool overlap_rendering = true;
  bool show_progress = true;     // progress bars on stderr
  // Optional progress hook (the Python API's callback); empty = none. Called with the work done so far and the
  // total: one unit per template rendered, per template encoded by F_ae and per template encoded by F_ist
  // (total = 3 x the number of templates; a batch is rendered, then encoded).
  std::function<void(int done, int total)> progress;
  void Check() const;
};

struct OnboardingReport {
  double render_seconds = 0;
  double crop_seconds = 0;
  double ae_seconds = 0;
  double ist_seconds = 0;
  double total_seconds = 0;
};

// `mesh_path` is recorded (and hashed, if it exists) in the bank. Throws on a bad mesh or no EGL.
TemplateBank OnboardObject(const TriangleMesh& mesh, const std::string& mesh_path, FeatureBackend& backend,
                           const OnboardingOptions& options = OnboardingOptions(),
                           OnboardingReport* report = nullptr);

// Object coordinates (mm, CV_32FC3, 0 where depth is 0) of a rendered depth map (camera z, mm) with the pixel-centre
// convention (pixel (i, j) at (i + 0.5, j + 0.5)).
cv::Mat ObjectCoordinatesFromDepth(const cv::Mat& depth, const CameraIntrinsics& camera, const Rigid3d& cam_from_obj);

// ObjectCoordinatesFromDepth at the pixels of a crop only: target x target CV_32FC3 (mm, 0 where the source is
// background or padding), `source` = CropSourceIndex(transform, depth.size()). Equal, bit for bit, to
// ApplyCropResizePad(ObjectCoordinatesFromDepth(depth, camera, cam_from_obj), transform) at ~1/6 of the pixels.
cv::Mat CroppedObjectCoordinates(const cv::Mat& depth, const cv::Mat& source, const CameraIntrinsics& camera,
                                 const Rigid3d& cam_from_obj);

}  // namespace gigapose
