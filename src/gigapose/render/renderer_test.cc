#include "gigapose/render/renderer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "gigapose/render/egl_context.h"
#include "gigapose/util/check.h"

namespace gigapose {
namespace {

CameraIntrinsics TestCamera(int width = 640, int height = 480) {
  return CameraIntrinsics(572.4114, 573.57043, 320.0 * width / 640, 240.0 * height / 480, width, height);
}

Rigid3d TiltedPose(const Eigen::Vector3d& t) {
  Eigen::Matrix3d r = (Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()) *
                       Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitZ()))
                          .toRotationMatrix();
  return Rigid3d(r, t);
}

// CPU ray casting of an axis-aligned box of half sizes `h` (object frame) at `cam_from_obj`: the camera z
// of the first hit of the ray through each pixel centre (i + 0.5, j + 0.5), 0 where the ray misses.
cv::Mat RaycastBox(const Eigen::Vector3d& h, const Rigid3d& cam_from_obj, const CameraIntrinsics& camera) {
  cv::Mat depth(camera.height, camera.width, CV_32F, cv::Scalar(0));
  const Rigid3d obj_from_cam = cam_from_obj.Inverse();
  const Eigen::Vector3d origin = obj_from_cam.translation;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector3d d_cam((x + 0.5 - camera.cx) / camera.fx, (y + 0.5 - camera.cy) / camera.fy, 1.0);
      const Eigen::Vector3d d = obj_from_cam.rotation * d_cam;  // parameter s along d = camera z
      double s_min = -std::numeric_limits<double>::infinity(), s_max = std::numeric_limits<double>::infinity();
      for (int k = 0; k < 3; ++k) {
        if (std::abs(d[k]) < 1e-12) {
          if (std::abs(origin[k]) > h[k]) s_min = std::numeric_limits<double>::infinity();
          continue;
        }
        double a = (-h[k] - origin[k]) / d[k], b = (h[k] - origin[k]) / d[k];
        if (a > b) std::swap(a, b);
        s_min = std::max(s_min, a);
        s_max = std::min(s_max, b);
      }
      if (s_min <= s_max && s_min > 0) depth.at<float>(y, x) = static_cast<float>(s_min);
    }
  }
  return depth;
}

// Number of pixels where the masks differ, and how many of those are not on a silhouette edge of `a`
// (an edge pixel has a 4-neighbour with the other label).
void CompareMasks(const cv::Mat& a, const cv::Mat& b, int* differ, int* differ_off_edge) {
  *differ = 0;
  *differ_off_edge = 0;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      const bool va = a.at<uchar>(y, x) != 0, vb = b.at<uchar>(y, x) != 0;
      if (va == vb) continue;
      ++*differ;
      bool edge = false;
      const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
      for (int k = 0; k < 4; ++k) {
        const int xx = x + dx[k], yy = y + dy[k];
        if (xx < 0 || yy < 0 || xx >= a.cols || yy >= a.rows) continue;
        if ((a.at<uchar>(yy, xx) != 0) != va) edge = true;
      }
      if (!edge) ++*differ_off_edge;
    }
  }
}

class RendererTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { renderer_ = Renderer::Create(RendererOptions()).release(); }
  static void TearDownTestSuite() {
    delete renderer_;
    renderer_ = nullptr;
  }
  void SetUp() override { renderer_->set_lighting(Lighting::kFlat); }
  static Renderer* renderer_;
};
Renderer* RendererTest::renderer_ = nullptr;

TEST_F(RendererTest, BoxDepthLiesOnSurfaceAndMaskMatchesRaycast) {
  const Eigen::Vector3f size(80, 60, 40);
  renderer_->AddMesh(1, MakeBoxMesh(size));
  const Rigid3d pose = TiltedPose(Eigen::Vector3d(10, -5, 400));
  const CameraIntrinsics camera = TestCamera();
  const RenderResult r = renderer_->Render({{1, pose}}, camera);
  ASSERT_EQ(r.depth.size(), cv::Size(640, 480));
  ASSERT_EQ(r.depth.type(), CV_32F);
  ASSERT_EQ(r.rgb.type(), CV_8UC3);
  ASSERT_EQ(r.instance_ids.type(), CV_32S);
  ASSERT_EQ(r.visible_masks.size(), 1u);

  const Eigen::Vector3d h = size.cast<double>() / 2;
  const Rigid3d obj_from_cam = pose.Inverse();
  int count = 0;
  double worst = 0;
  for (int y = 0; y < r.depth.rows; ++y) {
    for (int x = 0; x < r.depth.cols; ++x) {
      const float z = r.depth.at<float>(y, x);
      EXPECT_EQ(z > 0, r.instance_ids.at<int>(y, x) == 0);
      if (z <= 0) continue;
      ++count;
      const Eigen::Vector3d p = obj_from_cam * camera.Unproject(Eigen::Vector2d(x + 0.5, y + 0.5), z);
      const double distance = std::abs((p.cwiseAbs() - h).maxCoeff());  // to the surface, for points near it
      worst = std::max(worst, distance);
    }
  }
  EXPECT_GT(count, 5000);
  EXPECT_LT(worst, 1.0) << "mm off the box surface";

  const cv::Mat expected_depth = RaycastBox(h, pose, camera);
  const cv::Mat expected_mask = expected_depth > 0;
  int differ = 0, differ_off_edge = 0;
  CompareMasks(expected_mask, r.visible_masks[0], &differ, &differ_off_edge);
  EXPECT_EQ(differ_off_edge, 0);
  EXPECT_LT(differ, 0.01 * cv::countNonZero(expected_mask)) << differ << " pixels differ";
  // Depth agrees with the ray-cast depth wherever both see the box.
  double worst_depth = 0;
  for (int y = 0; y < r.depth.rows; ++y)
    for (int x = 0; x < r.depth.cols; ++x)
      if (r.depth.at<float>(y, x) > 0 && expected_depth.at<float>(y, x) > 0)
        worst_depth = std::max(worst_depth, std::abs(double(r.depth.at<float>(y, x)) - expected_depth.at<float>(y, x)));
  EXPECT_LT(worst_depth, 1.0);
}

TEST_F(RendererTest, AnyResolutionAndPixelCentres) {
  const Eigen::Vector3f size(50, 50, 50);
  renderer_->AddMesh(2, MakeBoxMesh(size));
  // Small odd image sizes: the pixel-centre convention is visible at every silhouette pixel.
  for (const cv::Size image_size : {cv::Size(37, 23), cv::Size(101, 203)}) {
    CameraIntrinsics camera(60.0, 61.0, 18.3, 11.7, image_size.width, image_size.height);
    const Rigid3d pose = TiltedPose(Eigen::Vector3d(3, 2, 300));
    const RenderResult r = renderer_->Render({{2, pose}}, camera);
    ASSERT_EQ(r.depth.size(), image_size);
    const cv::Mat expected = RaycastBox(size.cast<double>() / 2, pose, camera) > 0;
    int differ = 0, differ_off_edge = 0;
    CompareMasks(expected, r.visible_masks[0], &differ, &differ_off_edge);
    EXPECT_EQ(differ_off_edge, 0) << image_size;
    EXPECT_LE(differ, 2) << image_size;
  }
}

TEST_F(RendererTest, TexturedQuadQuadrantsAndOrientation) {
  // Texture in image row order (row 0 = top): red | green over blue | white.
  cv::Mat texture(2, 2, CV_8UC3);
  texture.at<cv::Vec3b>(0, 0) = cv::Vec3b(255, 0, 0);
  texture.at<cv::Vec3b>(0, 1) = cv::Vec3b(0, 255, 0);
  texture.at<cv::Vec3b>(1, 0) = cv::Vec3b(0, 0, 255);
  texture.at<cv::Vec3b>(1, 1) = cv::Vec3b(255, 255, 255);
  renderer_->AddMesh(3, MakeQuadMesh(100.0f, texture));
  // Camera on +z of the quad looking at it, object +x -> image right, object +y -> image up.
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  const Rigid3d pose(r, Eigen::Vector3d(0, 0, 400));
  const CameraIntrinsics camera = TestCamera();
  const RenderResult result = renderer_->Render({{3, pose}}, camera, RenderRequest{true, false, false, true});
  // The quadrant centres (+-25 mm) project to (320 +- 35.8, 240 -+ 35.8): the image looks like the texture.
  const double offset = 572.4114 * 25.0 / 400.0;
  // Bilinear texture filtering: a pixel centre is within half a pixel of the texel centre, so the colour
  // is within a few levels of the texel's.
  auto expect_colour = [&](double u, double v, const cv::Vec3b& expected, const char* what) {
    const cv::Vec3b c = result.rgb.at<cv::Vec3b>(int(std::floor(v)), int(std::floor(u)));
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(c[k], expected[k], 4) << what << ": " << c;
  };
  expect_colour(320 - offset, 240 - offset, cv::Vec3b(255, 0, 0), "top-left red");
  expect_colour(320 + offset, 240 - offset, cv::Vec3b(0, 255, 0), "top-right green");
  expect_colour(320 - offset, 240 + offset, cv::Vec3b(0, 0, 255), "bottom-left blue");
  expect_colour(320 + offset, 240 + offset, cv::Vec3b(255, 255, 255), "bottom-right white");
  // Plane depth 400 mm everywhere and normals facing the camera.
  const cv::Vec3f n = result.normals.at<cv::Vec3f>(240, 320);
  EXPECT_NEAR(n[2], -1.0f, 1e-5f);
  EXPECT_NEAR(result.depth.at<float>(240, 320), 400.0f, 1e-3f);
  // The back side renders too (two-sided), mirrored.
  Eigen::Matrix3d back;
  back << -1, 0, 0, 0, -1, 0, 0, 0, 1;
  const RenderResult behind = renderer_->Render({{3, Rigid3d(back, Eigen::Vector3d(0, 0, 400))}}, camera);
  const cv::Vec3b mirrored = behind.rgb.at<cv::Vec3b>(int(240 - offset), int(320 - offset));
  EXPECT_GT(mirrored[1], 250) << mirrored;  // green now top-left
  EXPECT_LT(mirrored[0], 5) << mirrored;
}

TEST_F(RendererTest, FlatLightingKeepsVertexColourAndShadedDarkens) {
  const Eigen::Vector3f color(0.2f, 0.4f, 0.6f);
  renderer_->AddMesh(4, MakeBoxMesh(Eigen::Vector3f(60, 60, 60), color));
  const Rigid3d pose = TiltedPose(Eigen::Vector3d(0, 0, 350));
  const CameraIntrinsics camera = TestCamera();
  const RenderResult flat = renderer_->Render({{4, pose}}, camera);
  const cv::Vec3b expected(51, 102, 153);
  int foreground = 0;
  for (int y = 0; y < flat.rgb.rows; ++y) {
    for (int x = 0; x < flat.rgb.cols; ++x) {
      const cv::Vec3b c = flat.rgb.at<cv::Vec3b>(y, x);
      if (flat.instance_ids.at<int>(y, x) < 0) {
        ASSERT_EQ(c, cv::Vec3b(0, 0, 0));
        continue;
      }
      ++foreground;
      for (int k = 0; k < 3; ++k) ASSERT_NEAR(c[k], expected[k], 1) << x << "," << y;
    }
  }
  EXPECT_GT(foreground, 1000);

  // Shaded: a face seen head-on with a headlight gets albedo * (ambient + intensity).
  RendererOptions options;
  options.lighting = Lighting::kShaded;
  options.ambient = 0.2f;
  options.light_intensity = 0.5f;
  options.background_color = Eigen::Vector3f(0, 1, 0);
  auto shaded_renderer = Renderer::Create(options);
  shaded_renderer->AddMesh(4, MakeBoxMesh(Eigen::Vector3f(60, 60, 60), color));
  const RenderResult shaded = shaded_renderer->Render({{4, Rigid3d(Eigen::Matrix3d::Identity(), {0, 0, 350})}}, camera);
  const cv::Vec3b c = shaded.rgb.at<cv::Vec3b>(240, 320);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(c[k], 0.7 * expected[k], 1.0);
  EXPECT_EQ(shaded.rgb.at<cv::Vec3b>(5, 5), cv::Vec3b(0, 255, 0));  // background colour
}

TEST_F(RendererTest, TwoBoxesOcclusionAndMasks) {
  const Eigen::Vector3f size_a(100, 100, 100), size_b(60, 60, 60);
  renderer_->AddMesh(10, MakeBoxMesh(size_a, Eigen::Vector3f(1, 0, 0)));
  renderer_->AddMesh(11, MakeBoxMesh(size_b, Eigen::Vector3f(0, 0, 1)));
  const Rigid3d pose_a = TiltedPose(Eigen::Vector3d(-20, 0, 500));
  const Rigid3d pose_b = TiltedPose(Eigen::Vector3d(30, 10, 330));
  const CameraIntrinsics camera = TestCamera();
  RenderRequest request;
  request.full_masks = true;
  request.xyz = true;
  // Far one first: the order of drawing must not matter.
  const RenderResult r = renderer_->Render({{10, pose_a}, {11, pose_b}}, camera, request);
  ASSERT_EQ(r.visible_masks.size(), 2u);
  ASSERT_EQ(r.full_masks.size(), 2u);

  const cv::Mat full_a = RaycastBox(size_a.cast<double>() / 2, pose_a, camera) > 0;
  const cv::Mat full_b = RaycastBox(size_b.cast<double>() / 2, pose_b, camera) > 0;
  int differ = 0, off_edge = 0;
  CompareMasks(full_a, r.full_masks[0], &differ, &off_edge);
  EXPECT_EQ(off_edge, 0);
  EXPECT_LT(differ, 0.01 * cv::countNonZero(full_a));
  CompareMasks(full_b, r.full_masks[1], &differ, &off_edge);
  EXPECT_EQ(off_edge, 0);
  EXPECT_LT(differ, 0.01 * cv::countNonZero(full_b));

  const cv::Mat overlap = r.full_masks[0] & r.full_masks[1];
  ASSERT_GT(cv::countNonZero(overlap), 1000) << "the test boxes must overlap";
  // The nearer box B wins in the overlap; visible A = full A minus full B, exactly.
  EXPECT_EQ(cv::countNonZero(overlap & ~r.visible_masks[1]), 0);
  EXPECT_EQ(cv::countNonZero(r.visible_masks[0] != (r.full_masks[0] & ~r.full_masks[1])), 0);
  EXPECT_EQ(cv::countNonZero(r.visible_masks[1] != r.full_masks[1]), 0);
  EXPECT_EQ(cv::countNonZero(r.visible_masks[0] & r.visible_masks[1]), 0);
  EXPECT_EQ(cv::countNonZero((r.visible_masks[0] | r.visible_masks[1]) != r.ForegroundMask()), 0);
  // Colours follow the instance map.
  for (int y = 0; y < r.rgb.rows; y += 3)
    for (int x = 0; x < r.rgb.cols; x += 3) {
      const int id = r.instance_ids.at<int>(y, x);
      const cv::Vec3b c = r.rgb.at<cv::Vec3b>(y, x);
      if (id == 0) {
        EXPECT_EQ(c, cv::Vec3b(255, 0, 0));
      } else if (id == 1) {
        EXPECT_EQ(c, cv::Vec3b(0, 0, 255));
      }
    }

  // xyz map: the object-frame point of the unprojected pixel centre, of the visible instance.
  double worst = 0;
  int checked = 0;
  for (int y = 0; y < r.rgb.rows; ++y)
    for (int x = 0; x < r.rgb.cols; ++x) {
      const int id = r.instance_ids.at<int>(y, x);
      const cv::Vec3f xyz = r.xyz.at<cv::Vec3f>(y, x);
      if (id < 0) {
        ASSERT_EQ(xyz, cv::Vec3f(0, 0, 0));
        continue;
      }
      const Rigid3d& pose = id == 0 ? pose_a : pose_b;
      const Eigen::Vector3d p =
          pose.Inverse() * camera.Unproject(Eigen::Vector2d(x + 0.5, y + 0.5), r.depth.at<float>(y, x));
      worst = std::max(worst, (p - Eigen::Vector3d(xyz[0], xyz[1], xyz[2])).norm());
      ++checked;
    }
  EXPECT_GT(checked, 10000);
  EXPECT_LT(worst, 0.1) << "mm";
}

TEST_F(RendererTest, BadInputs) {
  EXPECT_THROW(renderer_->Render({{12345, Rigid3d()}}, TestCamera()), Error);
  TriangleMesh empty;
  EXPECT_THROW(renderer_->AddMesh(99, empty), Error);
  RendererOptions options;
  options.znear_mm = 0;
  EXPECT_THROW(Renderer::Create(options), Error);
  // Empty instance list renders the background only.
  const RenderResult r = renderer_->Render({}, TestCamera(64, 48));
  EXPECT_EQ(cv::countNonZero(r.instance_ids >= 0), 0);
  EXPECT_EQ(cv::countNonZero(r.depth), 0);
}

TEST_F(RendererTest, FailedContextCreationLeavesLiveRendererWorking) {
  EglOptions options;
  options.platform = EglPlatform::kSurfaceless;
  options.gl_major = 9;  // no such OpenGL version
  try {
    EglContext::Create(options);
    FAIL() << "expected gigapose::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("OpenGL 9.3"), std::string::npos) << e.what();
  }
  renderer_->AddMesh(20, MakeBoxMesh(Eigen::Vector3f(40, 40, 40)));
  const RenderResult r = renderer_->Render({{20, Rigid3d(Eigen::Matrix3d::Identity(), {0, 0, 300})}}, TestCamera());
  EXPECT_GT(cv::countNonZero(r.visible_masks[0]), 1000);
}

TEST(EglContextTest, UnavailableDeviceGivesClearError) {
  EglOptions options;
  options.platform = EglPlatform::kDevice;
  options.device_index = 1000;
  try {
    EglContext::Create(options);
    FAIL() << "expected gigapose::Error";
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("no headless OpenGL"), std::string::npos) << message;
    EXPECT_NE(message.find("device index 1000"), std::string::npos) << message;
  }
  RendererOptions renderer_options;
  renderer_options.egl = options;
  EXPECT_THROW(Renderer::Create(renderer_options), Error);
}

TEST(EglContextTest, CreatesContext) {
  auto context = EglContext::Create();
  ASSERT_NE(context, nullptr);
  EXPECT_FALSE(context->gl_renderer().empty());
  EXPECT_FALSE(context->platform_name().empty());
}

}  // namespace
}  // namespace gigapose
