#pragma once

// The onboarded object: everything GigaPose needs about its templates at query time
// (docs/REFERENCE.md §6.4: the reference keeps these in GPU memory; we store them in a versioned file).
//
// Shapes (N = number of templates, 162 for level 1; P = 16x16 = 256 patches, row-major (row, col)):
//   ae_features   [N, ae_dim, 16, 16]  float32, L2-normalised over channels (F_ae)
//   ist_features  [N, ist_dim, 16, 16] float32 (F_ist backbone output, unnormalised)
//   masks         [N, 224, 224]        uint8 0/1 (the 224 crop's alpha)
//   patch_masks   [N, 256]             uint8 0/1 (masks sampled at pixel (14 i, 14 j), reference §4)
//   patch_xyz     [N, 256, 3]          float32 object coordinates (mm) at crop pixel (14 j, 14 i) of patch (i, j),
//                                       NaN where the template is empty (used by the EPnP variant)
//   crop_from_image[N]  M_T, template image (640x480) -> 224 crop
//   poses[N]      cam_from_obj of each template (mm), camera = template_camera (K_T)
//   crop_png[N]   the 224x224 RGB crops, PNG-encoded (for visualisation)
//
// File format (version 1): 16-byte magic "GIGAPOSE-BANK\0\0\1", uint64 little-endian JSON length, the JSON header
// (metadata + a blob table {name, dtype, shape, offset, nbytes}), then the blobs, 64-byte aligned. Features are
// stored as float16 or float32 (option); loading reads the file once.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/patch_grid.h"
#include "gigapose/geometry/crop.h"
#include "gigapose/geometry/rigid3.h"

namespace gigapose {

struct TemplateBank {
  static constexpr int kFormatVersion = 1;

  std::string object_name;        // free text (mesh file stem by default)
  std::string mesh_path;          // where the mesh was loaded from
  std::string mesh_hash;          // HashFile(mesh) at onboarding
  std::string mesh_units = "auto";  // units the mesh file was loaded with (mesh_io.h ParseMeshUnits text)
  std::string features_id;        // weights hash of the networks, or "oracle"
  std::string features_description;
  double diameter_mm = 0;
  int level = 1;                  // icosphere level of the templates
  double template_distance_mm = 400;
  // OnboardingOptions::inplane_smoothing_deg / _copies the F_ae features were made with (0 = none, the reference;
  // banks written before the option read as 0).
  double inplane_smoothing_deg = 0;
  int inplane_smoothing_copies = 1;
  CameraIntrinsics template_camera;

  int num_templates = 0;
  int ae_dim = 0;
  int ist_dim = 0;
  std::vector<Rigid3d> poses;
  std::vector<Eigen::Matrix3d> crop_from_image;
  std::vector<BoxXyxy> boxes;     // tight alpha boxes in the 640x480 template images
  std::vector<float> ae_features;
  std::vector<float> ist_features;
  std::vector<uint8_t> masks;
  std::vector<uint8_t> patch_masks;
  std::vector<float> patch_xyz;
  std::vector<std::vector<uint8_t>> crop_png;

  // Throws naming the inconsistent field.
  void Check() const;

  const float* AeFeatures(int n) const { return ae_features.data() + static_cast<size_t>(n) * ae_dim * 256; }
  const float* IstFeatures(int n) const { return ist_features.data() + static_cast<size_t>(n) * ist_dim * 256; }
  const uint8_t* Mask(int n) const { return masks.data() + static_cast<size_t>(n) * kCropSize * kCropSize; }
  // Template n's stored crop decoded: 224 x 224 CV_8UC3 RGB; empty when the bank keeps no crops.
  cv::Mat CropRgb(int n) const;
  const uint8_t* PatchMask(int n) const { return patch_masks.data() + static_cast<size_t>(n) * 256; }

  // Writes atomically. `half_features` stores F_ae/F_ist as float16 (half the size; ~1e-3 relative error).
  void Save(const std::string& path, bool half_features = true) const;
  // Throws naming the file: missing, not a bank, unknown version, truncated.
  static TemplateBank Load(const std::string& path);
};

}  // namespace gigapose
