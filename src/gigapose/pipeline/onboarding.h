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
  // Improvement over the reference (0 = off, the reference): each template's F_ae patch features are averaged
  // with those of copies of its crop rotated in-plane by -+ k / n x this angle (degrees; k = 1..n, n =
  // inplane_smoothing_copies; InplaneRotatedCrop, cells matched through the rotation), then L2-normalised.
  // Widens the in-plane angle an F_ae that is not invariant tolerates, for (1 + 2 n) x the templates' F_ae at
  // onboarding and no cost per query (docs/MODEL.md). Networks only (the oracle reads object coordinates that
  // the copies do not carry).
  double inplane_smoothing_deg = 0;
  int inplane_smoothing_copies = 1;  // n, copies per side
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
  // PoseEstimator::Onboard with the angle search on: its index and the retrieval's, built now rather than at the
  // first detection (0 when it is off).
  double search_index_seconds = 0;
  double total_seconds = 0;
};

// `mesh_path` is recorded (and hashed, if it exists) in the bank. Throws on a bad mesh or no EGL.
TemplateBank OnboardObject(const TriangleMesh& mesh, const std::string& mesh_path, FeatureBackend& backend,
                           const OnboardingOptions& options = OnboardingOptions(),
                           OnboardingReport* report = nullptr);

// F_ae of a batch of template crops with OnboardingOptions::inplane_smoothing_*: [N, AeDim, 16, 16], each cell
// the L2-normalised sum of its own feature and those of the cells of the 2 x copies_per_side rotated copies
// (InplaneRotatedCrop about the centre of the crop's mask box, at -+ k / copies_per_side x degrees) that map into
// it (RotatedCopyMatches). One AeFeatures call for the crops and one for the copies.
std::vector<float> InplaneSmoothedAeFeatures(FeatureBackend& backend, const std::vector<CropInput>& batch,
                                             double degrees, int copies_per_side);

// Object coordinates (mm, CV_32FC3, 0 where depth is 0) of a rendered depth map (camera z, mm) with the pixel-centre
// convention (pixel (i, j) at (i + 0.5, j + 0.5)).
cv::Mat ObjectCoordinatesFromDepth(const cv::Mat& depth, const CameraIntrinsics& camera, const Rigid3d& cam_from_obj);

// ObjectCoordinatesFromDepth at the pixels of a crop only: target x target CV_32FC3 (mm, 0 where the source is
// background or padding), `source` = CropSourceIndex(transform, depth.size()). Equal, bit for bit, to
// ApplyCropResizePad(ObjectCoordinatesFromDepth(depth, camera, cam_from_obj), transform) at ~1/6 of the pixels.
cv::Mat CroppedObjectCoordinates(const cv::Mat& depth, const cv::Mat& source, const CameraIntrinsics& camera,
                                 const Rigid3d& cam_from_obj);

}  // namespace gigapose
