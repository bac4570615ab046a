#include "gigapose/train/keypoint_sampler.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "gigapose/geometry/crop.h"
#include "gigapose/geometry/rotation.h"
#include "gigapose/geometry/sim2.h"
#include "gigapose/geometry/template_poses.h"
#include "gigapose/render/renderer.h"
#include "gigapose/util/check.h"

namespace gigapose {
namespace {

// A crop of a rendered view: tight box of `mask`, CropResizePad to 224 (what training does).
CropView MakeCropView(const cv::Mat& mask, const CameraIntrinsics& camera, const Rigid3d& cam_from_obj,
                      CropTransform* transform_out = nullptr) {
  const CropTransform transform = ComputeCropResizePad(TightBox(mask), 224);
  CropView view;
  view.crop_mask = ApplyCropResizePad(mask, transform);
  view.crop_from_image = transform.crop_from_image;
  view.camera = camera;
  view.cam_from_obj = cam_from_obj;
  if (transform_out != nullptr) *transform_out = transform;
  return view;
}

TEST(KeypointSampler, IdenticalViewsMapEveryPatchToItself) {
  const CameraIntrinsics camera(600, 600, 112, 112, 224, 224);
  CropView view;
  view.crop_mask = cv::Mat(224, 224, CV_8U, cv::Scalar(255));
  view.camera = camera;
  view.cam_from_obj = Rigid3d(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 500));
  const cv::Mat depth(224, 224, CV_32F, cv::Scalar(480.0f));  // a fronto-parallel plane
  const PatchCorrespondences corr = SamplePatchCorrespondences(view, depth, view);
  ASSERT_EQ(corr.num_valid(), 256);
  for (int slot = 0; slot < 256; ++slot) {
    EXPECT_EQ(corr.matches[slot].query, PatchCell::FromIndex(slot)) << "query patch order";
    EXPECT_EQ(corr.matches[slot].templ, corr.matches[slot].query);
    EXPECT_NEAR(corr.template_points[slot].x(), 14 * (slot % 16) + 7, 1e-6);
  }
  EXPECT_NEAR(RelativeScale(view, view), 1.0, 1e-12);
  EXPECT_NEAR(RelativeInplane(view, view), 0.0, 1e-9);
}

TEST(KeypointSampler, MasksAndMissingDepthInvalidate) {
  const CameraIntrinsics camera(600, 600, 112, 112, 224, 224);
  CropView query;
  query.crop_mask = cv::Mat(224, 224, CV_8U, cv::Scalar(0));
  query.crop_mask(cv::Rect(0, 0, 112, 224)).setTo(255);  // left half of the query
  query.camera = camera;
  query.cam_from_obj = Rigid3d(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 500));
  CropView templ = query;
  templ.crop_mask = cv::Mat(224, 224, CV_32F, cv::Scalar(0.0f));
  templ.crop_mask(cv::Rect(0, 0, 224, 112)).setTo(1.0f);  // top half of the template
  cv::Mat depth(224, 224, CV_32F, cv::Scalar(480.0f));
  depth(cv::Rect(0, 0, 56, 56)).setTo(0.0f);  // no depth in the top-left 4x4 patches
  const PatchCorrespondences corr = SamplePatchCorrespondences(query, depth, templ);
  EXPECT_EQ(corr.num_valid(), 8 * 8 - 4 * 4);
  std::vector<bool> matched(256, false);
  for (const PatchMatch& m : corr.matches) matched[m.query.index()] = true;
  for (int slot = 0; slot < 256; ++slot) {
    const int kx = slot % 16, ky = slot / 16;
    const bool valid = kx < 8 && ky < 8 && !(kx < 4 && ky < 4);
    EXPECT_EQ(matched[slot], valid) << slot;
  }
  EXPECT_THROW(SamplePatchCorrespondences(query, cv::Mat(224, 224, CV_16U), templ), gigapose::Error);
  CropView bad = query;
  bad.crop_mask = cv::Mat(100, 100, CV_8U);
  EXPECT_THROW(SamplePatchCorrespondences(bad, depth, templ), gigapose::Error);
}

TEST(KeypointSampler, ScaleAndInplaneFollowTheReferenceFormulas) {
  CropView query, templ;
  query.camera = CameraIntrinsics(800, 800, 320, 240, 640, 480);
  templ.camera = TemplateCamera();
  query.crop_from_image << 2.0, 0, -10, 0, 2.0, 5, 0, 0, 1;
  templ.crop_from_image << 0.5, 0, 3, 0, 0.5, 1, 0, 0, 1;
  const Eigen::Matrix3d r_t = TemplatePoses(1, 400)[37].rotation;
  query.cam_from_obj = Rigid3d(RotationZ(1.0) * r_t, Eigen::Vector3d(10, -20, 1000));
  templ.cam_from_obj = Rigid3d(r_t, Eigen::Vector3d(0, 0, 400));
  EXPECT_NEAR(RelativeScale(query, templ), (400.0 / 1000.0) * (2.0 / 0.5) * (800.0 / 572.4114), 1e-12);
  EXPECT_NEAR(RelativeInplane(query, templ), 1.0, 1e-9);
  query.cam_from_obj.rotation = RotationZ(-0.5) * r_t;
  EXPECT_NEAR(RelativeInplane(query, templ), 2 * M_PI - 0.5, 1e-9);
}

// With the renderer: each GT pair shows the same surface point in both crops (compared on the xyz maps).
TEST(KeypointSampler, RenderedPairsShowTheSameSurfacePoint) {
  std::unique_ptr<Renderer> renderer;
  try {
    renderer = Renderer::Create();
  } catch (const gigapose::Error& e) {
    FAIL() << "no EGL renderer: " << e.what();
  }
  renderer->AddMesh(1, MakeBoxMesh(Eigen::Vector3f(90, 60, 40)));
  const std::vector<Rigid3d> templates = TemplatePoses(1, 400);
  const CameraIntrinsics query_camera(700, 690, 330, 235, 640, 480);
  const CameraIntrinsics template_camera = TemplateCamera();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  RenderRequest request;
  request.xyz = true;
  int total_valid = 0, total_good = 0;
  std::vector<double> errors;
  for (int trial = 0; trial < 6; ++trial) {
    const Eigen::Matrix3d r_q = RandomRotation(u(rng), u(rng), u(rng));
    const Rigid3d query_pose(r_q, Eigen::Vector3d(40 * (u(rng) - 0.5), 40 * (u(rng) - 0.5), 450 + 300 * u(rng)));
    const Rigid3d template_pose = templates[NearestTemplateIndex(templates, r_q)];
    const RenderResult q = renderer->Render({{1, query_pose}}, query_camera, request);
    const RenderResult t = renderer->Render({{1, template_pose}}, template_camera, request);
    CropTransform q_transform, t_transform;
    const CropView query = MakeCropView(q.visible_masks[0], query_camera, query_pose, &q_transform);
    const CropView templ = MakeCropView(t.visible_masks[0], template_camera, template_pose, &t_transform);
    const cv::Mat t_xyz_crop = ApplyCropResizePad(t.xyz, t_transform);
    const PatchCorrespondences corr = SamplePatchCorrespondences(query, q.depth, templ);
    EXPECT_GT(corr.num_valid(), 20) << "trial " << trial;
    // One template patch spans 14 / s_T template pixels, i.e. this many mm on the object at 400 mm.
    const double patch_mm = 14.0 / SimilarityScale(templ.crop_from_image) * 400.0 / template_camera.fx;
    const Eigen::Matrix3d image_from_crop_q = InverseCropTransform(query.crop_from_image);
    for (const PatchMatch& m : corr.matches) {
      const Eigen::Vector2d p = m.query.Centre();
      const Eigen::Vector2d qp = ApplyAffine2d(image_from_crop_q, p);
      const cv::Vec3f xq = q.xyz.at<cv::Vec3f>(static_cast<int>(qp.y()), static_cast<int>(qp.x()));
      // Nearest template surface point inside the GT template patch.
      double best = 1e30;
      const PatchCell tp = m.templ;
      for (int y = 14 * tp.y; y < 14 * tp.y + 14; ++y) {
        for (int x = 14 * tp.x; x < 14 * tp.x + 14; ++x) {
          const cv::Vec3f xt = t_xyz_crop.at<cv::Vec3f>(y, x);
          if (xt == cv::Vec3f(0, 0, 0)) continue;
          best = std::min(best, cv::norm(xt - xq));
        }
      }
      errors.push_back(best / patch_mm);
      ++total_valid;
      if (best < patch_mm) ++total_good;
    }
  }
  ASSERT_GT(total_valid, 100);
  std::sort(errors.begin(), errors.end());
  std::cerr << "valid " << total_valid << ", within one patch " << total_good << ", median error "
            << errors[errors.size() / 2] << " patches, p95 " << errors[errors.size() * 95 / 100] << "\n";
  // Without an occlusion test (as the reference) a point hidden in the template view can still be matched,
  // so a few pairs may land on another face; the bulk must be within a fraction of a patch.
  EXPECT_GE(total_good, 0.95 * total_valid) << total_good << " / " << total_valid;
  EXPECT_LT(errors[errors.size() / 2], 0.25) << "median error in patches";
}

}  // namespace
}  // namespace gigapose
