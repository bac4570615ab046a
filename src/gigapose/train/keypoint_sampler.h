#pragma once

// Ground-truth patch correspondences and relative scale / in-plane angle of one query/template pair
// (torch-free). Port of the reference's KeyPointSampler.sample_pts (src/dataloader/keypoints.py l.97-207,
// docs/REFERENCE.md §9.3) and get_relative_scale_inplane (src/lib3d/torch.py l.132-147, §5.2).
//
// Frames and units: cam_from_obj in mm (OpenCV camera); pixel (x, y) = (column, row) in continuous
// coordinates, as the reference uses them (pixel (i, j) covers [i, i+1) x [j, j+1)); crops are
// image_size x image_size (224) with crop_from_image = the reference's M (geometry/crop.h).
//
// Algorithm, for each of the grid x grid (16 x 16) query patch centres p = (14 kx + 7, 14 ky + 7):
//   1. keep it if the query crop mask at floor(p) >= 0.5;
//   2. q = M_Q^-1 p (full query image), depth z = query depth at (floor qx, floor qy), X = z K_Q^-1 (q, 1);
//   3. X' = cam_from_obj_T * cam_from_obj_Q^-1 * X; r = M_T * project(K_T, X');
//   4. keep it if 0 <= r < 224 (both axes) and the template crop mask at floor(r) >= 0.5;
//   5. query patch = (kx, ky), template patch = (floor(rx / 14), floor(ry / 14)); -1 marks invalid.
// No occlusion or depth-consistency test, as the reference. Differences (documented): a query depth <= 0 or a
// point off the query image / behind the template camera is invalid instead of producing garbage.

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/patch_grid.h"
#include "gigapose/geometry/rigid3.h"

namespace gigapose {

struct KeypointSamplerOptions {
  int image_size = 224;         // crop size of both networks (LocalSimilarity image_size)
  int patch_size = 14;          // ViT patch (LocalSimilarity patch_size): 16 x 16 grid at 224
  double mask_threshold = 0.5;  // keypoints.py: mask >= 0.5 on both crops
  void Check() const;
  int grid() const { return image_size / patch_size; }
};

// One side of a pair: the crop of a full image and its camera / pose.
struct CropView {
  cv::Mat crop_mask;              // image_size x image_size, CV_8U (0/255 or 0/1) or CV_32F in [0, 1]
  Eigen::Matrix3d crop_from_image = Eigen::Matrix3d::Identity();  // M (full image -> crop)
  CameraIntrinsics camera;        // K of the full image
  Rigid3d cam_from_obj;           // object pose, mm
};

struct PatchCorrespondences {
  // The GT pairs (query patch (kx, ky) -> template patch floor(r / patch_size)) in query patch order
  // (ky * grid + kx); similarity and predictions unused. The reference's tensors hold them in grid*grid slots
  // with (-1, -1) for the others (trainer.h CollateBatch builds that layout).
  std::vector<PatchMatch> matches;
  // The reprojected template-crop point r of each match (px, continuous).
  std::vector<Eigen::Vector2d> template_points;
  int num_valid() const { return static_cast<int>(matches.size()); }
};

// GT correspondences. `query_depth`: full query image depth (CV_32F, mm, camera z; 0 = none), the image
// of query.camera. Throws on inconsistent sizes/types.
PatchCorrespondences SamplePatchCorrespondences(const CropView& query, const cv::Mat& query_depth,
                                                const CropView& template_view,
                                                const KeypointSamplerOptions& options = KeypointSamplerOptions());

// GT relative scale (template crop -> query crop) s = (z_T / z_Q) (s_Q / s_T) (f_Q / f_T), with z = the
// translation z of cam_from_obj, s_X = ||M_X[0:2, 0]|| and f = fx.
double RelativeScale(const CropView& query, const CropView& template_view);

// GT in-plane angle in [0, 2 pi): the first angle of as_euler("zxy") of R_Q R_T^T (geometry/rotation.h).
double RelativeInplane(const CropView& query, const CropView& template_view);

}  // namespace gigapose
