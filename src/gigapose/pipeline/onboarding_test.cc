#include "gigapose/pipeline/onboarding.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include <opencv2/imgproc.hpp>

#include "gigapose/mesh/mesh_io.h"
#include "gigapose/pipeline/zero_backend_testing.h"
#include "gigapose/retrieval/local_similarity.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && a.isContinuous() && b.isContinuous() &&
         std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

using testing::ZeroBackend;

// Features that identify their crop (F_ae: the crop's mean red per patch; F_ist: its mask per patch), so that a
// bank whose features were stored out of order or against the wrong template differs. Throws from the
// `fail_at`-th AeFeatures call (1-based; 0 = never).
class CropSumBackend : public ZeroBackend {
 public:
  explicit CropSumBackend(int fail_at = 0) : ZeroBackend(false), fail_at_(fail_at) {}
  std::vector<float> AeFeatures(const std::vector<CropInput>& crops) override {
    GP_CHECK(++calls_ != fail_at_) << "CropSumBackend: failing AeFeatures call " << calls_ << " as asked";
    std::vector<float> out;
    for (const CropInput& crop : crops) {
      for (int p = 0; p < 256; ++p) {
        const cv::Rect patch(14 * (p % 16), 14 * (p / 16), 14, 14);
        out.push_back(static_cast<float>(cv::mean(crop.rgb(patch))[0]));
      }
    }
    return out;
  }
  std::vector<float> IstFeatures(const std::vector<CropInput>& crops) override {
    std::vector<float> out;
    for (const CropInput& crop : crops) {
      for (int p = 0; p < 256; ++p) out.push_back(crop.mask.at<uint8_t>(14 * (p / 16) + 7, 14 * (p % 16) + 7));
    }
    return out;
  }

 private:
  int fail_at_;
  int calls_ = 0;
};

TriangleMesh ExampleMesh() {
  MeshLoadOptions load;
  load.units = MeshUnits::kMillimetres;
  return LoadMesh(JoinPaths(testing::SourceDir(), "examples/lmo_obj5/obj_000005.ply"), load);
}

// Level 0 (42 views, to keep the tests short), no progress bars.
OnboardingOptions Level0Options(int batch_size = OnboardingOptions().batch_size) {
  OnboardingOptions options;
  options.render.level = 0;
  options.show_progress = false;
  options.batch_size = batch_size;
  return options;
}

// OnboardObject's crops (through CropSourceIndex, object coordinates at the crop pixels only) against the
// full-image path it replaced (CropTemplate, ObjectCoordinatesFromDepth of the whole view, ApplyCropResizePad):
// every bank array bit for bit, on the LM-O example mesh (level 0: 42 views), with the full-crop object
// coordinates (a backend that reads them) and with the patch points only.
class OnboardingCropPath : public ::testing::TestWithParam<bool> {};

TEST_P(OnboardingCropPath, EqualsTheFullImagePath) {
  const TriangleMesh mesh = ExampleMesh();
  const OnboardingOptions options = Level0Options();
  ZeroBackend backend(/*needs_xyz=*/GetParam());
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

INSTANTIATE_TEST_SUITE_P(ObjectCoordinates, OnboardingCropPath, ::testing::Bool(),
                         [](const auto& info) { return info.param ? "FullCrop" : "PatchPointsOnly"; });

// Rendering the next batch on a second thread (the default) gives the bank of rendering and encoding in turn, with
// every template's features beside its own geometry; batches of 5 make the last batch partial (42 = 8 x 5 + 2).
TEST(Onboarding, OverlappedRenderingGivesTheSequentialBank) {
  const TriangleMesh mesh = ExampleMesh();
  OnboardingOptions options = Level0Options(/*batch_size=*/5);
  std::vector<std::pair<int, int>> progress;
  options.progress = [&](int done, int total) { progress.emplace_back(done, total); };
  CropSumBackend a, b;
  options.overlap_rendering = false;
  const TemplateBank sequential = OnboardObject(mesh, "", a, options);
  progress.clear();
  options.overlap_rendering = true;
  OnboardingReport report;
  const TemplateBank overlapped = OnboardObject(mesh, "", b, options, &report);
  ASSERT_EQ(overlapped.num_templates, 42);
  EXPECT_EQ(overlapped.ae_features, sequential.ae_features);
  EXPECT_EQ(overlapped.ist_features, sequential.ist_features);
  EXPECT_EQ(overlapped.masks, sequential.masks);
  EXPECT_EQ(overlapped.patch_masks, sequential.patch_masks);
  EXPECT_EQ(overlapped.crop_png, sequential.crop_png);
  EXPECT_EQ(std::memcmp(overlapped.patch_xyz.data(), sequential.patch_xyz.data(), 4 * overlapped.patch_xyz.size()), 0);
  for (int n = 0; n < overlapped.num_templates; ++n) {
    EXPECT_EQ(overlapped.poses[n].rotation, sequential.poses[n].rotation) << n;
    // The F_ist stand-in is the patch-centre mask: it must be this template's.
    for (int p = 0; p < 256; ++p) {
      const int y = 14 * (p / 16) + 7, x = 14 * (p % 16) + 7;
      ASSERT_EQ(overlapped.ist_features[256 * n + p], overlapped.Mask(n)[224 * y + x]) << "template " << n;
    }
  }
  // Progress: monotonic, ends at 3 x 42.
  ASSERT_FALSE(progress.empty());
  for (size_t i = 1; i < progress.size(); ++i) EXPECT_GE(progress[i].first, progress[i - 1].first);
  EXPECT_EQ(progress.back(), std::make_pair(126, 126));
  EXPECT_GT(report.render_seconds, 0);
  EXPECT_GT(report.total_seconds, 0);
}

// F_ae = the colour at the cell centre, (R, G, B): with a crop coloured by the pixel's own position, a cell's
// smoothed feature says where the pixels averaged into it came from.
class CentreColourBackend : public ZeroBackend {
 public:
  CentreColourBackend() : ZeroBackend(false) {}
  int AeDim() const override { return 3; }
  std::vector<float> AeFeatures(const std::vector<CropInput>& crops) override {
    calls.push_back(static_cast<int>(crops.size()));
    std::vector<float> out(crops.size() * 3 * kPatchCount);
    for (size_t i = 0; i < crops.size(); ++i) {
      for (int cell = 0; cell < kPatchCount; ++cell) {
        const Eigen::Vector2d c = PatchCell::FromIndex(cell).Centre();
        const cv::Vec3f v = crops[i].rgb.at<cv::Vec3f>(static_cast<int>(c.y()), static_cast<int>(c.x()));
        for (int k = 0; k < 3; ++k) out[(i * 3 + k) * kPatchCount + cell] = v[k];
      }
    }
    return out;
  }
  std::vector<int> calls;  // crops per AeFeatures call
};

TEST(Onboarding, InplaneSmoothingAveragesTheRotatedCopiesCellByCell) {
  // A disc coloured (x / 224, y / 224, 0.5): every feature has the same third component, so the direction of a
  // smoothed feature gives the mean position (x, y) of what was summed.
  CropInput crop;
  crop.mask = cv::Mat::zeros(kCropSize, kCropSize, CV_8U);
  cv::circle(crop.mask, cv::Point(112, 112), 100, cv::Scalar(1), cv::FILLED);
  crop.rgb = cv::Mat::zeros(kCropSize, kCropSize, CV_32FC3);
  for (int y = 0; y < kCropSize; ++y) {
    for (int x = 0; x < kCropSize; ++x) {
      if (crop.mask.at<uint8_t>(y, x)) crop.rgb.at<cv::Vec3f>(y, x) = cv::Vec3f(x / 224.0f, y / 224.0f, 0.5f);
    }
  }
  CentreColourBackend backend;
  const std::vector<float> plain = backend.AeFeatures({crop});
  const std::vector<float> smoothed = InplaneSmoothedAeFeatures(backend, {crop, crop}, 20.0, 2);
  EXPECT_EQ(backend.calls, (std::vector<int>{1, 2, 8})) << "the crops, then their 2 x 2 copies, in one call each";
  ASSERT_EQ(smoothed.size(), 2 * plain.size());
  int inside = 0, cells = 0, moved = 0;
  for (int cell = 0; cell < kPatchCount; ++cell) {
    const Eigen::Vector2d c = PatchCell::FromIndex(cell).Centre();
    if (std::hypot(c.x() - 112, c.y() - 112) > 90) continue;  // away from the rim, where copies fall outside
    ++cells;
    const float* f = smoothed.data();
    const double norm = std::sqrt(f[cell] * f[cell] + f[kPatchCount + cell] * f[kPatchCount + cell] +
                                  f[2 * kPatchCount + cell] * f[2 * kPatchCount + cell]);
    EXPECT_NEAR(norm, 1.0, 1e-5) << "L2-normalised";
    const double b = f[2 * kPatchCount + cell];  // the third component, 0.5 before the normalisation
    const double x = 0.5 * f[cell] / b * 224, y = 0.5 * f[kPatchCount + cell] / b * 224;
    const Eigen::Vector2d corner = PatchCell::FromIndex(cell).Corner();
    if (x >= corner.x() - 2 && x <= corner.x() + 16 && y >= corner.y() - 2 && y <= corner.y() + 16) ++inside;
    if (std::abs(x - c.x()) > 0.5 || std::abs(y - c.y()) > 0.5) ++moved;  // the copies' pixels are off-centre
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(smoothed[3 * kPatchCount + k * kPatchCount + cell], smoothed[k * kPatchCount + cell]) << "same crop";
    }
  }
  EXPECT_GT(cells, 100);
  EXPECT_EQ(inside, cells) << "each cell averages pixels of its own cell only";
  EXPECT_GT(moved, cells / 2) << "the copies contributed";
}

TEST(Onboarding, InplaneSmoothingNeedsNetworkFeatures) {
  OnboardingOptions options = Level0Options();
  options.inplane_smoothing_deg = 22.5;
  ZeroBackend reads_xyz(/*needs_xyz=*/true);
  EXPECT_THROW(OnboardObject(ExampleMesh(), "", reads_xyz, options), Error);
  options.inplane_smoothing_deg = 95;
  EXPECT_THROW(options.Check(), Error);
}

// A backend error in the middle of onboarding stops the render thread and reaches the caller with its message
// (no hang, no std::terminate), in both modes.
TEST(Onboarding, BackendErrorStopsOnboarding) {
  const TriangleMesh mesh = ExampleMesh();
  OnboardingOptions options = Level0Options(/*batch_size=*/4);
  for (const bool overlap : {true, false}) {
    options.overlap_rendering = overlap;
    CropSumBackend backend(/*fail_at=*/2);
    try {
      OnboardObject(mesh, "", backend, options);
      ADD_FAILURE() << "no error (overlap " << overlap << ")";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("failing AeFeatures call 2"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace gigapose
