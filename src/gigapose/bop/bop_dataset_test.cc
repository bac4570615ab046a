#include "gigapose/bop/bop_dataset.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// ../shared/data/lmo-mini: one real LM-O image with its official BOP files (too large for the repository).
std::string LmoDir() { return testing::SharedPath("data/lmo-mini"); }

TEST(BopDataset, ReadsLmoMini) {
  GIGAPOSE_SKIP_WITHOUT_SHARED("data/lmo-mini");
  const BopDataset dataset(LmoDir());
  EXPECT_EQ(dataset.SceneIds(), std::vector<int>{2});
  const BopCameraInfo camera = dataset.CameraInfo();
  EXPECT_EQ(camera.width, 640);
  EXPECT_EQ(camera.height, 480);
  EXPECT_EQ(camera.fx, 572.4114);
  const BopImageCamera& image_camera = dataset.ImageCamera(2, 3);
  EXPECT_EQ(image_camera.K(0, 0), 572.4114);
  EXPECT_EQ(image_camera.K(1, 2), 242.04899);
  EXPECT_EQ(image_camera.depth_scale, 1.0);
  const auto& gts = dataset.ImageGt(2, 3);
  ASSERT_EQ(gts.size(), 8u);
  const std::vector<int> obj_ids = {1, 5, 6, 8, 9, 10, 11, 12};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(gts[i].obj_id, obj_ids[i]);
  EXPECT_GT(gts[1].t.z(), 500);  // mm
  const auto& infos = dataset.ImageGtInfo(2, 3);
  ASSERT_EQ(infos.size(), 8u);
  EXPECT_NEAR(infos[1].visib_fract, 0.962, 5e-4);
  EXPECT_EQ(infos[1].bbox_obj, Eigen::Vector4i(376, 226, 60, 91));
  const auto& models = dataset.ModelsInfo(true);
  EXPECT_EQ(models.size(), 8u);
  EXPECT_EQ(models.at(10).symmetries_discrete.size(), 1u);
  EXPECT_EQ(dataset.ModelPath(5, true), JoinPaths(JoinPaths(LmoDir(), "models_eval"), "obj_000005.ply"));
  const auto targets = dataset.ReadTargets();
  ASSERT_EQ(targets.size(), 1u);
  EXPECT_EQ(targets[0].obj_id, 5);
  EXPECT_EQ(dataset.ReadTargets("test_targets_bop19_im3_all.json").size(), 8u);
  const cv::Mat rgb = dataset.ReadRgb(2, 3);
  EXPECT_EQ(rgb.type(), CV_8UC3);
  EXPECT_EQ(rgb.cols, 640);
  const cv::Mat depth = dataset.ReadDepthMm(2, 3);
  EXPECT_EQ(depth.type(), CV_32F);
  EXPECT_EQ(depth.rows, 480);
  // The watering can (obj 5) is ~0.5-1.5 m away at its bbox centre.
  const float d = depth.at<float>(226 + 45, 376 + 30);
  EXPECT_GT(d, 500.f);
  EXPECT_LT(d, 1500.f);
  const cv::Mat mask = dataset.ReadMask(2, 3, 1, true);
  EXPECT_GT(cv::countNonZero(mask), 1000);
}

TEST(BopDataset, ClearErrors) {
  EXPECT_THROW(BopDataset("/nonexistent/dataset"), Error);
  const std::string dir = testing::CreateTestDir();
  CreateDirs(JoinPaths(dir, "test/000001"));
  const BopDataset dataset(dir);
  try {
    dataset.ModelsInfo(true);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::AllOf(::testing::HasSubstr("models_info.json"), ::testing::HasSubstr(dir)));
  }
  EXPECT_THROW(dataset.ImageGt(1, 3), Error);  // no scene_gt.json
  WriteTextFile(JoinPaths(dir, "test/000001/scene_gt.json"), R"({"3": [{"obj_id": 1, "cam_R_m2c": [1, 0, 0]}]})");
  try {
    dataset.ImageGt(1, 3);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::AllOf(::testing::HasSubstr("scene_gt.json"), ::testing::HasSubstr("gt 0")));
  }
  WriteTextFile(JoinPaths(dir, "targets.json"), R"([{"scene_id": 1}])");
  EXPECT_THROW(dataset.ReadTargets(JoinPaths(dir, "targets.json")), Error);
}

}  // namespace
}  // namespace gigapose
