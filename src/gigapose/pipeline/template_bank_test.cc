#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

#include "gigapose/geometry/template_poses.h"
#include "gigapose/pipeline/template_bank.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

TemplateBank RandomBank(int n, int ae_dim, int ist_dim) {
  std::mt19937 rng(7);
  std::normal_distribution<float> normal;
  TemplateBank bank;
  bank.object_name = "test";
  bank.mesh_path = "mesh.ply";
  bank.mesh_hash = "0123456789abcdef";
  bank.features_id = "weights-hash";
  bank.features_description = "random";
  bank.diameter_mm = 123.4;
  bank.template_camera = TemplateCamera();
  bank.num_templates = n;
  bank.ae_dim = ae_dim;
  bank.ist_dim = ist_dim;
  const std::vector<Rigid3d> poses = TemplatePoses(1);
  for (int i = 0; i < n; ++i) {
    bank.poses.push_back(poses[i]);
    bank.boxes.push_back(BoxXyxy{10 + i, 20, 300, 400});
    bank.crop_from_image.push_back(ComputeCropResizePad(bank.boxes.back()).crop_from_image);
    bank.crop_png.push_back({1, 2, 3, static_cast<uint8_t>(i)});
  }
  for (int i = 0; i < n * ae_dim * 256; ++i) bank.ae_features.push_back(normal(rng));
  for (int i = 0; i < n * ist_dim * 256; ++i) bank.ist_features.push_back(normal(rng));
  for (int i = 0; i < n * 224 * 224; ++i) bank.masks.push_back(static_cast<uint8_t>(rng() % 2));
  for (int i = 0; i < n * 256; ++i) bank.patch_masks.push_back(static_cast<uint8_t>(rng() % 2));
  for (int i = 0; i < n * 256 * 3; ++i) bank.patch_xyz.push_back(i % 7 == 0 ? NAN : normal(rng));
  return bank;
}

TEST(TemplateBank, SaveLoadRoundTripFloat32AndFloat16) {
  const std::string dir = testing::CreateTestDir();
  const TemplateBank bank = RandomBank(5, 8, 4);
  for (bool half : {false, true}) {
    const std::string path = JoinPaths(dir, half ? "half.bank" : "full.bank");
    bank.Save(path, half);
    const TemplateBank loaded = TemplateBank::Load(path);
    EXPECT_EQ(loaded.num_templates, 5);
    EXPECT_EQ(loaded.mesh_hash, bank.mesh_hash);
    EXPECT_EQ(loaded.features_id, bank.features_id);
    EXPECT_DOUBLE_EQ(loaded.diameter_mm, 123.4);
    EXPECT_EQ(loaded.masks, bank.masks);
    EXPECT_EQ(loaded.patch_masks, bank.patch_masks);
    EXPECT_EQ(loaded.crop_png, bank.crop_png);
    EXPECT_EQ(loaded.boxes[3].x1, 13);
    EXPECT_LT((loaded.poses[2].rotation - bank.poses[2].rotation).norm(), 1e-12);
    EXPECT_LT((loaded.crop_from_image[4] - bank.crop_from_image[4]).norm(), 1e-12);
    const double tolerance = half ? 2e-3 : 0.0;
    for (size_t i = 0; i < bank.ae_features.size(); ++i) {
      ASSERT_NEAR(loaded.ae_features[i], bank.ae_features[i], tolerance * std::abs(bank.ae_features[i]) + 1e-7);
    }
    for (size_t i = 0; i < bank.patch_xyz.size(); ++i) {
      if (std::isnan(bank.patch_xyz[i])) {
        EXPECT_TRUE(std::isnan(loaded.patch_xyz[i]));
      } else {
        EXPECT_EQ(loaded.patch_xyz[i], bank.patch_xyz[i]);
      }
    }
  }
}

TEST(TemplateBank, RejectsBadFiles) {
  const std::string dir = testing::CreateTestDir();
  EXPECT_THROW(TemplateBank::Load(JoinPaths(dir, "missing.bank")), Error);
  const std::string garbage = JoinPaths(dir, "garbage.bank");
  WriteTextFile(garbage, "this is not a bank at all, just text");
  try {
    TemplateBank::Load(garbage);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not a gigapose template bank"), std::string::npos) << e.what();
  }
  // Truncated: a valid bank cut in half.
  const std::string full = JoinPaths(dir, "full.bank");
  RandomBank(3, 4, 4).Save(full, false);
  std::vector<char> bytes = ReadBinaryFile(full);
  bytes.resize(bytes.size() / 2);
  const std::string truncated = JoinPaths(dir, "truncated.bank");
  WriteBinaryFile(truncated, bytes.data(), bytes.size());
  try {
    TemplateBank::Load(truncated);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
  }
  // Unknown version.
  bytes = ReadBinaryFile(full);
  bytes[15] = 9;
  WriteBinaryFile(truncated, bytes.data(), bytes.size());
  try {
    TemplateBank::Load(truncated);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("version 9"), std::string::npos) << e.what();
  }
}

TEST(TemplateBank, CheckRejectsInconsistentShapes) {
  TemplateBank bank = RandomBank(2, 4, 4);
  bank.ae_features.pop_back();
  EXPECT_THROW(bank.Check(), Error);
}

}  // namespace
}  // namespace gigapose
