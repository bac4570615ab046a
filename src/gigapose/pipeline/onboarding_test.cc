#include "gigapose/pipeline/onboarding.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include <opencv2/imgproc.hpp>

#include "gigapose/mesh/mesh_io.h"
#include "gigapose/retrieval/local_similarity.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && a.isContinuous() && b.isContinuous() &&
         std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

// Features of zeros: the bank's geometry without networks.
class ZeroBackend : public FeatureBackend {
 public:
  std::string Id() const override { return "zero"; }
  std::string Description() const override { return "zeros"; }
  int AeDim() const override { return 1; }
  int IstDim() const override { return 1; }
  std::vector<float> AeFeatures(const std::vector<CropInput>& crops) override { return Zeros(crops.size()); }
  std::vector<float> IstFeatures(const std::vector<CropInput>& crops) override { return Zeros(crops.size()); }
  void Regress(const float*, const float*, std::vector<PatchMatch>*, const RegressionContext&) override {}
  static std::vector<float> Zeros(size_t n) { return std::vector<float>(n * 256, 0.0f); }
};

// OnboardObject's crops (through CropSourceIndex, object coordinates at the crop pixels only) against the
// full-image path it replaced (CropTemplate, ObjectCoordinatesFromDepth of the whole view, ApplyCropResizePad):
// every bank array bit for bit, on the LM-O example mesh (level 0: 42 views).
TEST(Onboarding, CropPathEqualsTheFullImagePath) {
  MeshLoadOptions load;
  load.units = MeshUnits::kMillimetres;
  const TriangleMesh mesh = LoadMesh(JoinPaths(testing::SourceDir(), "examples/lmo_obj5/obj_000005.ply"), load);
  OnboardingOptions options;
  options.render.level = 0;
  options.show_progress = false;
  ZeroBackend backend;
  const TemplateBank bank = OnboardObject(mesh, "", backend, options);
  const TemplateSet set = RenderTemplates(mesh, options.render);
  ASSERT_EQ(bank.num_templates, static_cast<int>(set.views.size()));
  for (int n = 0; n < bank.num_templates; ++n) {
    const TemplateView& view = set.views[n];
    const TemplateCrop crop = CropTemplate(view.rgba);
    const cv::Mat xyz_full = ObjectCoordinatesFromDepth(view.depth, set.camera, view.cam_from_obj);
    const cv::Mat xyz = ApplyCropResizePad(xyz_full, crop.transform);
    const cv::Mat source = CropSourceIndex(crop.transform, view.depth.size());
    EXPECT_TRUE(SameBytes(CroppedObjectCoordinates(view.depth, source, set.camera, view.cam_from_obj), xyz));
    EXPECT_TRUE(SameBytes(GatherPixels(view.rgba, source), crop.rgba)) << "view " << n;
    EXPECT_EQ(bank.crop_from_image[n], crop.transform.crop_from_image) << "view " << n;
    EXPECT_EQ(bank.boxes[n].x1, crop.transform.box.x1);
    EXPECT_EQ(bank.boxes[n].y2, crop.transform.box.y2);
    EXPECT_EQ(bank.poses[n].rotation, view.cam_from_obj.rotation);
    cv::Mat alpha;
    cv::extractChannel(crop.rgba, alpha, 3);
    const cv::Mat mask01 = (alpha > 0) / 255;
    EXPECT_EQ(std::memcmp(bank.Mask(n), mask01.data, 224 * 224), 0) << "view " << n;
    const std::vector<uint8_t> patch_mask = PatchMaskFromImageMask(mask01.ptr<uint8_t>(), 224, 224, 16);
    EXPECT_EQ(std::memcmp(&bank.patch_masks[256 * n], patch_mask.data(), 256), 0) << "view " << n;
    for (int p = 0; p < 256; ++p) {
      const int y = 14 * (p / 16), x = 14 * (p % 16);
      const cv::Vec3f expected = xyz.at<cv::Vec3f>(y, x);
      for (int k = 0; k < 3; ++k) {
        const float got = bank.patch_xyz[(256 * n + p) * 3 + k];
        if (mask01.at<uint8_t>(y, x)) {
          EXPECT_EQ(std::memcmp(&got, &expected[k], sizeof(float)), 0) << "view " << n << " patch " << p;
        } else {
          EXPECT_TRUE(std::isnan(got));
        }
      }
    }
  }
}

}  // namespace
}  // namespace gigapose
