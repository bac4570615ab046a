#pragma once

// 2D similarity / affine transforms as 3x3 homogeneous matrices acting on pixel (x, y) = (column, row).
//
// GigaPose uses three of them (docs/REFERENCE.md §3.2, §7, §8):
//   crop_from_image (the reference's "M"): full image -> 224 crop, [[s,0,tx],[0,s,ty],[0,0,1]];
//   query_from_template (the RANSAC "M"): template-crop pixels -> query-crop pixels, s*R(theta) | t;
//   A = image_from_crop(query) * query_from_template * crop_from_image(template).

#include <Eigen/Core>

namespace gigapose {

// [[scale*c, -scale*s, tx], [scale*s, scale*c, ty], [0, 0, 1]] with (c, s) used as given
// (the reference does not normalise (cos, sin) at inference, so |(c, s)| multiplies the scale).
Eigen::Matrix3d MakeSimilarity2d(double scale, double c, double s, const Eigen::Vector2d& translation);

// Closed-form inverse of a crop transform [[s,0,tx],[0,s,ty],[0,0,1]] (src/lib3d/torch.py::inverse_affine);
// throws if the matrix is not of that form.
Eigen::Matrix3d InverseCropTransform(const Eigen::Matrix3d& crop_from_image);

// ||M[0:2, 0]||: the scale of a similarity.
double SimilarityScale(const Eigen::Matrix3d& m);
// The rotation angle atan2(M10, M00) of a similarity.
double SimilarityAngle(const Eigen::Matrix3d& m);

Eigen::Vector2d ApplyAffine2d(const Eigen::Matrix3d& m, const Eigen::Vector2d& p);

}  // namespace gigapose
