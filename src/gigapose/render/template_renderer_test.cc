#include "gigapose/render/template_renderer.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/geometry/template_poses.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// A grey 20x20x100 column with a red 30x30x10 cap on its +z end.
TriangleMesh ColumnWithRedTop() {
  TriangleMesh mesh = MakeBoxMesh(Eigen::Vector3f(20, 20, 100), Eigen::Vector3f(0.5f, 0.5f, 0.5f));
  TriangleMesh cap = MakeBoxMesh(Eigen::Vector3f(30, 30, 10), Eigen::Vector3f(1, 0, 0));
  cap.Transform(1.0f, Eigen::Vector3f(0, 0, 55));
  const int base = static_cast<int>(mesh.vertices.size());
  for (size_t i = 0; i < cap.vertices.size(); ++i) {
    mesh.vertices.push_back(cap.vertices[i]);
    mesh.normals.push_back(cap.normals[i]);
    mesh.colors.push_back(cap.colors[i]);
  }
  for (const auto& f : cap.faces) mesh.faces.push_back(f + Eigen::Vector3i::Constant(base));
  return mesh;
}

TEST(TemplateRenderer, ViewsPosesMasksAndUpAxis) {
  TemplateRenderOptions options;
  options.level = 0;
  int calls = 0;
  const TemplateSet set = RenderTemplates(ColumnWithRedTop(), options, [&](int done, int total) {
    ++calls;
    EXPECT_EQ(done, calls);
    EXPECT_EQ(total, 42);
  });
  ASSERT_EQ(set.views.size(), 42u);
  EXPECT_EQ(calls, 42);
  const std::vector<Rigid3d> poses = TemplatePoses(0, 400.0);
  int equatorial = 0;
  for (size_t i = 0; i < set.views.size(); ++i) {
    const TemplateView& view = set.views[i];
    ASSERT_EQ(view.rgba.type(), CV_8UC4);
    ASSERT_EQ(view.rgba.size(), cv::Size(640, 480));
    EXPECT_TRUE(view.cam_from_obj.rotation.isApprox(poses[i].rotation, 1e-12));
    EXPECT_NEAR(view.cam_from_obj.translation.z(), 400.0, 1e-9);
    double red_rows = 0, grey_rows = 0;
    int red = 0, grey = 0;
    for (int y = 0; y < view.rgba.rows; ++y)
      for (int x = 0; x < view.rgba.cols; ++x) {
        const cv::Vec4b p = view.rgba.at<cv::Vec4b>(y, x);
        const float z = view.depth.at<float>(y, x);
        ASSERT_TRUE(p[3] == 0 || p[3] == 255);
        ASSERT_EQ(p[3] == 255, z > 0);
        if (p[3] == 0) {
          ASSERT_EQ(p, cv::Vec4b(0, 0, 0, 0));  // black transparent background
          continue;
        }
        ASSERT_GT(z, 400 - 70);
        ASSERT_LT(z, 400 + 70);
        if (p == cv::Vec4b(255, 0, 0, 255)) {
          red_rows += y;
          ++red;
        } else if (p == cv::Vec4b(128, 128, 128, 255)) {
          grey_rows += y;
          ++grey;
        }
      }
    // Camera near the equator (|z| of the camera position small): the object's +z (red cap) appears up.
    const Eigen::Vector3d camera_in_obj = -(view.cam_from_obj.rotation.transpose() * view.cam_from_obj.translation);
    if (std::abs(camera_in_obj.z()) < 0.3 * 400 && red > 0 && grey > 0) {
      ++equatorial;
      EXPECT_LT(red_rows / red, grey_rows / grey - 20) << "view " << i;
    }
  }
  EXPECT_GE(equatorial, 6);
}

TEST(TemplateRenderer, Level1Has162Views) {
  TemplateRenderOptions options;
  const TemplateSet set = RenderTemplates(MakeBoxMesh(Eigen::Vector3f(50, 50, 50)), options);
  EXPECT_EQ(set.views.size(), 162u);
  options.level = 3;
  EXPECT_THROW(RenderTemplates(MakeBoxMesh(Eigen::Vector3f(50, 50, 50)), options), Error);
}

TEST(TemplateRenderer, CropIsTightAndSquare) {
  TemplateRenderOptions options;
  options.level = 0;
  const TemplateSet set = RenderTemplates(ColumnWithRedTop(), options);
  for (size_t i = 0; i < set.views.size(); i += 7) {
    const TemplateCrop crop = CropTemplate(set.views[i].rgba);
    ASSERT_EQ(crop.rgba.size(), cv::Size(224, 224));
    ASSERT_EQ(crop.rgba.type(), CV_8UC4);
    cv::Mat alpha, crop_alpha;
    cv::extractChannel(set.views[i].rgba, alpha, 3);
    cv::extractChannel(crop.rgba, crop_alpha, 3);
    const BoxXyxy box = TightBox(alpha);
    EXPECT_EQ(crop.transform.box.x1, box.x1);
    EXPECT_EQ(crop.transform.box.y2, box.y2);
    // The longer side of the object fills the crop (within the nearest-resize rounding).
    const BoxXyxy crop_box = TightBox(crop_alpha);
    EXPECT_GE(std::max(crop_box.width(), crop_box.height()), 222) << "view " << i;
    // M_T maps the box corners into the crop.
    const Eigen::Vector3d corner = crop.transform.crop_from_image * Eigen::Vector3d(box.x1, box.y1, 1);
    EXPECT_NEAR(corner.x(), crop.transform.pad_left, 1e-3);
    EXPECT_NEAR(corner.y(), crop.transform.pad_top, 1e-3);
  }
  // An empty template falls back to the full image.
  const TemplateCrop empty = CropTemplate(cv::Mat(480, 640, CV_8UC4, cv::Scalar(0, 0, 0, 0)));
  EXPECT_EQ(empty.transform.box.x2, 640);
  EXPECT_EQ(empty.transform.box.y2, 480);
  EXPECT_THROW(CropTemplate(cv::Mat(10, 10, CV_8UC3)), Error);
}

// The template path (lean shader, RGBA + depth only) gives exactly the images of a default render: RGB, alpha =
// 255 where instance_ids >= 0, depth.
TEST(TemplateRenderer, ViewsEqualTheDefaultRender) {
  TemplateRenderOptions options;
  options.level = 0;
  const TriangleMesh mesh = ColumnWithRedTop();
  const TemplateSet set = RenderTemplates(mesh, options);
  auto renderer = Renderer::Create();
  renderer->AddMesh(0, mesh);
  for (size_t i = 0; i < set.views.size(); i += 5) {
    const RenderResult r = renderer->Render({{0, set.views[i].cam_from_obj}}, options.camera);
    cv::Mat channels[4];
    cv::split(set.views[i].rgba, channels);
    cv::Mat rgb;
    cv::merge(channels, 3, rgb);
    EXPECT_EQ(cv::norm(rgb, r.rgb, cv::NORM_INF), 0) << "view " << i;
    EXPECT_EQ(cv::countNonZero(channels[3] != (r.instance_ids >= 0)), 0) << "view " << i;
    EXPECT_EQ(std::memcmp(set.views[i].depth.data, r.depth.data, r.depth.total() * sizeof(float)), 0) << "view " << i;
  }
}

// CropSourceIndex + GatherPixels equal ApplyCropResizePad on random images (letterboxed both ways, up- and
// down-scaled, boxes over the image border); the alpha box equals TightBox.
TEST(TemplateRenderer, CropSourceIndexEqualsApplyCropResizePad) {
  cv::RNG rng(7);
  cv::Mat image(480, 640, CV_32FC3);
  rng.fill(image, cv::RNG::UNIFORM, -100, 100);
  const BoxXyxy boxes[] = {{100, 50, 400, 300}, {0, 0, 640, 480}, {300, 200, 333, 410}, {10, 20, 500, 61},
                           {600, 400, 700, 520}, {-30, -10, 90, 150}, {320, 240, 321, 241}, {5, 7, 229, 231}};
  for (const BoxXyxy& box : boxes) {
    const CropTransform transform = ComputeCropResizePad(box, 224);
    const cv::Mat source = CropSourceIndex(transform, image.size());
    ASSERT_EQ(source.size(), cv::Size(224, 224));
    const cv::Mat expected = ApplyCropResizePad(image, transform), gathered = GatherPixels(image, source);
    EXPECT_EQ(std::memcmp(expected.data, gathered.data, expected.total() * expected.elemSize()), 0)
        << "box " << box.x1 << " " << box.y1 << " " << box.x2 << " " << box.y2;
  }
  for (int trial = 0; trial < 20; ++trial) {
    cv::Mat rgba(480, 640, CV_8UC4, cv::Scalar::all(0));
    for (int k = 0; k < trial % 4 + 1; ++k) {
      const cv::Point p(rng.uniform(0, 640), rng.uniform(0, 480));
      cv::circle(rgba, p, rng.uniform(1, 60), cv::Scalar(10, 20, 30, 255), -1);
    }
    cv::Mat alpha;
    cv::extractChannel(rgba, alpha, 3);
    const BoxXyxy expected = TightBox(alpha), box = TemplateCropTransform(rgba).box;
    EXPECT_TRUE(box.x1 == expected.x1 && box.y1 == expected.y1 && box.x2 == expected.x2 && box.y2 == expected.y2)
        << "trial " << trial;
  }
}

TEST(TemplateRenderer, SaveLoadRoundTripAndAtomicity) {
  TemplateRenderOptions options;
  options.level = 0;
  const TemplateSet set = RenderTemplates(ColumnWithRedTop(), options);
  const std::string root = testing::CreateTestDir();
  const std::string dir = JoinPaths(root, "templates");
  SaveTemplates(dir, set, TemplateSaveOptions{true, false});
  EXPECT_TRUE(FileExists(JoinPaths(dir, "000000.png")));
  EXPECT_TRUE(FileExists(JoinPaths(dir, "000041_depth.png")));
  EXPECT_TRUE(FileExists(JoinPaths(dir, "poses.json")));
  EXPECT_TRUE(FileExists(JoinPaths(dir, "crops/000041.png")));
  EXPECT_TRUE(FileExists(JoinPaths(dir, "crops.json")));
  int entries = 0;
  for (const auto& entry : std::filesystem::directory_iterator(root)) {
    ++entries;
    EXPECT_EQ(entry.path().filename(), "templates");  // no temporary left behind
  }
  EXPECT_EQ(entries, 1);

  const TemplateSet loaded = LoadTemplates(dir);
  ASSERT_EQ(loaded.views.size(), set.views.size());
  EXPECT_EQ(loaded.level, 0);
  EXPECT_DOUBLE_EQ(loaded.camera.fx, 572.4114);
  EXPECT_DOUBLE_EQ(loaded.camera.fy, 573.57043);
  EXPECT_EQ(loaded.camera.width, 640);
  for (size_t i = 0; i < set.views.size(); ++i) {
    EXPECT_EQ(cv::countNonZero(loaded.views[i].rgba.reshape(1) != set.views[i].rgba.reshape(1)), 0);
    double max_diff = cv::norm(loaded.views[i].depth, set.views[i].depth, cv::NORM_INF);
    EXPECT_LE(max_diff, 0.5) << "depth is rounded to whole mm";
    EXPECT_TRUE(loaded.views[i].cam_from_obj.rotation.isApprox(set.views[i].cam_from_obj.rotation, 1e-12));
  }

  // A non-empty existing directory is not touched without overwrite.
  EXPECT_THROW(SaveTemplates(dir, set), Error);
  EXPECT_TRUE(FileExists(JoinPaths(dir, "crops.json")));
  SaveTemplates(dir, set, TemplateSaveOptions{false, true});
  EXPECT_FALSE(FileExists(JoinPaths(dir, "crops.json")));
  EXPECT_TRUE(FileExists(JoinPaths(dir, "poses.json")));
  EXPECT_THROW(LoadTemplates(root), Error);
}

TEST(TemplateRenderer, ContactSheet) {
  std::vector<cv::Mat> crops(20, cv::Mat(224, 224, CV_8UC4, cv::Scalar(255, 0, 0, 255)));
  const std::string path = JoinPaths(testing::CreateTestDir(), "sheet.png");
  WriteContactSheet(path, crops, 64, 6);
  const cv::Mat sheet = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(sheet.empty());
  EXPECT_EQ(sheet.cols, 6 * 64);
  EXPECT_EQ(sheet.rows, 4 * 64);
  // A cell centre shows the crop's colour (red; BGR on disk).
  EXPECT_EQ(sheet.at<cv::Vec3b>(32 + 64, 32 + 64), cv::Vec3b(0, 0, 255));
}

}  // namespace
}  // namespace gigapose
