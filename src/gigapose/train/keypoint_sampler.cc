#include "gigapose/train/keypoint_sampler.h"

#include <cmath>
#include <limits>

#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/sim2.h"
#include "gigapose/util/check.h"

namespace gigapose {

void KeypointSamplerOptions::Check() const {
  GP_CHECK(image_size > 0) << "KeypointSamplerOptions.image_size must be > 0, got " << image_size;
  GP_CHECK(patch_size > 0 && image_size % patch_size == 0)
      << "KeypointSamplerOptions.patch_size must divide image_size " << image_size << ", got " << patch_size;
  GP_CHECK(mask_threshold > 0 && mask_threshold <= 1)
      << "KeypointSamplerOptions.mask_threshold must be in (0, 1], got " << mask_threshold;
}

namespace {

// Mask value in [0, 1] at integer pixel (x, y); 0 outside.
double MaskAt(const cv::Mat& mask, int x, int y) {
  if (x < 0 || y < 0 || x >= mask.cols || y >= mask.rows) return 0.0;
  if (mask.type() == CV_32F) return mask.at<float>(y, x);
  const uint8_t v = mask.at<uint8_t>(y, x);
  return v > 1 ? v / 255.0 : static_cast<double>(v);
}

void CheckMask(const cv::Mat& mask, int size, const char* what) {
  GP_CHECK(mask.rows == size && mask.cols == size && (mask.type() == CV_8U || mask.type() == CV_32F))
      << "SamplePatchCorrespondences: " << what << " crop mask must be " << size << "x" << size
      << " CV_8U or CV_32F, got " << mask.cols << "x" << mask.rows << " type " << mask.type();
}

}  // namespace

PatchCorrespondences SamplePatchCorrespondences(const CropView& query, const cv::Mat& query_depth,
                                                const CropView& template_view, const KeypointSamplerOptions& options) {
  options.Check();
  CheckMask(query.crop_mask, options.image_size, "query");
  CheckMask(template_view.crop_mask, options.image_size, "template");
  GP_CHECK(!query_depth.empty() && query_depth.type() == CV_32F)
      << "SamplePatchCorrespondences: query depth must be CV_32F (mm), got type " << query_depth.type();
  query.camera.Check();
  template_view.camera.Check();

  const int grid = options.grid();
  const int num = grid * grid;
  PatchCorrespondences out;
  out.matches.reserve(num);

  const Eigen::Matrix3d image_from_crop_q = InverseCropTransform(query.crop_from_image);
  const Rigid3d template_from_query = template_view.cam_from_obj * query.cam_from_obj.Inverse();
  const double size = options.image_size;

  for (int ky = 0; ky < grid; ++ky) {
    for (int kx = 0; kx < grid; ++kx) {
      const Eigen::Vector2d p(options.patch_size * kx + options.patch_size / 2,
                              options.patch_size * ky + options.patch_size / 2);
      if (MaskAt(query.crop_mask, static_cast<int>(std::floor(p.x())), static_cast<int>(std::floor(p.y()))) <
          options.mask_threshold) {
        continue;
      }
      const Eigen::Vector2d q = ApplyAffine2d(image_from_crop_q, p);
      const int qx = static_cast<int>(std::floor(q.x())), qy = static_cast<int>(std::floor(q.y()));
      if (qx < 0 || qy < 0 || qx >= query_depth.cols || qy >= query_depth.rows) continue;
      const double z = query_depth.at<float>(qy, qx);
      if (!(z > 0)) continue;
      const Eigen::Vector3d x_in_template = template_from_query * query.camera.Unproject(q, z);
      if (!(x_in_template.z() > 0)) continue;
      const Eigen::Vector2d r =
          ApplyAffine2d(template_view.crop_from_image, template_view.camera.Project(x_in_template));
      if (!(r.x() >= 0 && r.y() >= 0 && r.x() < size && r.y() < size)) continue;
      const int rx = static_cast<int>(std::floor(r.x())), ry = static_cast<int>(std::floor(r.y()));
      if (MaskAt(template_view.crop_mask, rx, ry) < options.mask_threshold) continue;
      PatchMatch m;
      m.query = {kx, ky};
      m.templ = {rx / options.patch_size, ry / options.patch_size};
      out.matches.push_back(m);
      out.template_points.push_back(r);
    }
  }
  return out;
}

double RelativeScale(const CropView& query, const CropView& template_view) {
  const double z_q = query.cam_from_obj.translation.z();
  const double z_t = template_view.cam_from_obj.translation.z();
  GP_CHECK(z_q > 0 && z_t > 0) << "RelativeScale: object depths must be > 0, got query " << z_q << " template "
                               << z_t;
  const double s_q = SimilarityScale(query.crop_from_image);
  const double s_t = SimilarityScale(template_view.crop_from_image);
  return (z_t / z_q) * (s_q / s_t) * (query.camera.fx / template_view.camera.fx);
}

double RelativeInplane(const CropView& query, const CropView& template_view) {
  return InplaneAngleZxy(query.cam_from_obj.rotation, template_view.cam_from_obj.rotation);
}

}  // namespace gigapose
