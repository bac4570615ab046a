#pragma once

// The patch grid of GigaPose's 224 x 224 crops (reference: DINOv2/14 at 224, ISTNet stride 16 at 256) and the one
// patch correspondence type that retrieval produces, the regression heads annotate and the estimators consume.
//
// Cells: (x, y) = (column, row) on the 16 x 16 grid, flat index = y * 16 + x. A cell's pixel in the crop, as
// RANSAC uses it, is its top-left corner (14 x, 14 y) (the reference comments out the + 7 centre offset).

#include <Eigen/Core>

namespace gigapose {

inline constexpr int kPatchSize = 14;                     // pixels per patch side
inline constexpr int kPatchGrid = 16;                     // patches per crop side
inline constexpr int kPatchCount = kPatchGrid * kPatchGrid;  // 256: also the score divisor of the reference
inline constexpr int kCropSize = kPatchGrid * kPatchSize;    // 224

struct PatchCell {
  int x = 0, y = 0;  // column, row
  int index() const { return y * kPatchGrid + x; }
  static PatchCell FromIndex(int index) { return {index % kPatchGrid, index / kPatchGrid}; }
  // The top-left pixel of the patch in its crop (the reference's patch -> pixel rule).
  Eigen::Vector2d Corner() const { return Eigen::Vector2d(kPatchSize * x, kPatchSize * y); }
  Eigen::Vector2d Centre() const { return Corner() + Eigen::Vector2d::Constant(kPatchSize / 2.0); }
  bool operator==(const PatchCell& o) const { return x == o.x && y == o.y; }
  bool operator!=(const PatchCell& o) const { return !(*this == o); }
};

// One correspondence between a query-crop patch and a template-crop patch (the reference's tar_pts / src_pts pair),
// with the retrieval's similarity and the predictions of the regression heads for it.
struct PatchMatch {
  PatchCell query;        // the query patch (the reference's "tar")
  PatchCell templ;        // the template patch (the reference's "src")
  float similarity = 0;   // the retrieval's masked cosine similarity of the pair (score_q)
  // F_ist heads, inference path (set by the feature backend's Regress): the linear relative scale (template crop
  // -> query crop) and the raw tanh (cos, sin), NOT normalised (reference §5.2, §7).
  float scale = 1.0f;
  float cos = 1.0f;
  float sin = 0.0f;
};

}  // namespace gigapose
