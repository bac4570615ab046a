#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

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
  TemplateBank bank = RandomBank(5, 8, 4);
  bank.inplane_smoothing_deg = 22.5;
  bank.inplane_smoothing_copies = 2;
  for (bool half : {false, true}) {
    const std::string path = JoinPaths(dir, half ? "half.bank" : "full.bank");
    bank.Save(path, half);
    const TemplateBank loaded = TemplateBank::Load(path);
    EXPECT_EQ(loaded.num_templates, 5);
    EXPECT_EQ(loaded.mesh_hash, bank.mesh_hash);
    EXPECT_EQ(loaded.features_id, bank.features_id);
    EXPECT_DOUBLE_EQ(loaded.diameter_mm, 123.4);
    EXPECT_DOUBLE_EQ(loaded.inplane_smoothing_deg, 22.5);
    EXPECT_EQ(loaded.inplane_smoothing_copies, 2);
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

// CropRgb decodes a stored crop (PNG of BGR, as onboarding writes it) to RGB; a bank without crops gives an empty
// image, and an index out of range is refused.
TEST(TemplateBank, CropRgbDecodesTheStoredCropToRgb) {
  TemplateBank bank;
  bank.object_name = "crop_test";
  bank.num_templates = 1;
  EXPECT_TRUE(bank.CropRgb(0).empty());
  cv::Mat bgr(224, 224, CV_8UC3, cv::Scalar(0, 0, 0));
  bgr.at<cv::Vec3b>(10, 20) = cv::Vec3b(0, 0, 255);  // red in BGR
  bank.crop_png.resize(1);
  cv::imencode(".png", bgr, bank.crop_png[0]);
  const cv::Mat rgb = bank.CropRgb(0);
  ASSERT_EQ(rgb.type(), CV_8UC3);
  ASSERT_EQ(rgb.rows, 224);
  EXPECT_EQ(rgb.at<cv::Vec3b>(10, 20), cv::Vec3b(255, 0, 0));
  EXPECT_THROW(bank.CropRgb(1), gigapose::Error);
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

// Fuzzing regressions (docs/FUZZING.md; the headers are also in fuzz/corpus/template_bank_header/). Each test
// saves a small bank, edits one field of its JSON header and lays the file out again as Save does.
class TemplateBankHeader : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::CreateTestDir();
    const std::string path = JoinPaths(dir_, "good.bank");
    RandomBank(2, 4, 4).Save(path, /*half_features=*/false);
    const std::vector<char> file = ReadBinaryFile(path);
    uint64_t json_size = 0;
    std::memcpy(&json_size, file.data() + 16, 8);
    header_ = nlohmann::json::parse(file.begin() + 24, file.begin() + 24 + static_cast<std::ptrdiff_t>(json_size));
    size_t start = 24 + json_size;
    while (start % 64 != 0) ++start;
    blobs_.assign(file.begin() + static_cast<std::ptrdiff_t>(start), file.end());
  }

  // Writes the bank with `header` as `name`; returns its path.
  std::string WriteBank(const std::string& name, const nlohmann::json& header) {
    const std::string json = header.dump();
    std::vector<char> file(16);
    const char magic[16] = {'G', 'I', 'G', 'A', 'P', 'O', 'S', 'E', '-', 'B', 'A', 'N', 'K', 0, 0, 1};
    std::memcpy(file.data(), magic, 16);
    const uint64_t size = json.size();
    file.insert(file.end(), reinterpret_cast<const char*>(&size), reinterpret_cast<const char*>(&size) + 8);
    file.insert(file.end(), json.begin(), json.end());
    while (file.size() % 64 != 0) file.push_back(0);
    file.insert(file.end(), blobs_.begin(), blobs_.end());
    const std::string path = JoinPaths(dir_, name);
    WriteBinaryFile(path, file.data(), file.size());
    return path;
  }

  // Writes the bank with `header` and returns the error of loading it (fails the test if it loads).
  std::string LoadError(const std::string& name, const nlohmann::json& header) {
    const std::string path = WriteBank(name, header);
    try {
      TemplateBank::Load(path);
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      return e.what();
    }
    ADD_FAILURE() << name << " loaded";
    return "";
  }

  nlohmann::json& Blob(nlohmann::json& header, const std::string& name) {
    for (nlohmann::json& blob : header["blobs"]) {
      if (blob["name"] == name) return blob;
    }
    throw Error("no blob " + name);
  }

  std::string dir_;
  nlohmann::json header_;
  std::vector<char> blobs_;
};

TEST_F(TemplateBankHeader, TheFixtureLoads) {
  nlohmann::json h = header_;
  h["object_name"] = "still fine";
  EXPECT_EQ(TemplateBank::Load(WriteBank("unedited.bank", h)).object_name, "still fine");
}

TEST_F(TemplateBankHeader, FuzzShortArraysAreErrorsNotOutOfBoundsReads) {
  nlohmann::json h = header_;
  h["template_camera"].erase(5);  // cam[5] read past the end
  EXPECT_NE(LoadError("camera.bank", h).find("template_camera"), std::string::npos);
  h = header_;
  h["poses"][0]["R"] = {1, 0};  // RigidFromBop read 9 doubles from 2 (heap-buffer-overflow)
  EXPECT_NE(LoadError("pose.bank", h).find("poses[0].R"), std::string::npos);
  h = header_;
  h["crop_from_image"][1] = {1, 2, 3};
  EXPECT_NE(LoadError("crop.bank", h).find("crop_from_image[1]"), std::string::npos);
  h = header_;
  h["boxes_xyxy"].erase(1);
  EXPECT_NE(LoadError("boxes.bank", h).find("boxes_xyxy"), std::string::npos);
}

TEST_F(TemplateBankHeader, FuzzOutOfRangeNumbersAreErrors) {
  nlohmann::json h = header_;
  h["level"] = 1e300;  // converted to int with undefined behaviour
  EXPECT_NE(LoadError("level.bank", h).find("level"), std::string::npos);
  h = header_;
  h["num_templates"] = -1;  // crop_png.resize(-1): std::length_error escaped
  EXPECT_NE(LoadError("negative.bank", h).find("num_templates"), std::string::npos);
  h = header_;
  h["boxes_xyxy"][0][2] = 3e9;
  EXPECT_NE(LoadError("box.bank", h).find("boxes_xyxy[0]"), std::string::npos);
}

TEST_F(TemplateBankHeader, FuzzBlobsOutsideTheFileOrOfTheWrongSizeAreErrors) {
  nlohmann::json h = header_;
  Blob(h, "ae_features")["nbytes"] = Blob(h, "ae_features")["nbytes"].get<int64_t>() - 1;  // memcpy overflowed
  EXPECT_NE(LoadError("odd.bank", h).find("not a multiple of 4"), std::string::npos);
  h = header_;
  Blob(h, "masks")["offset"] = 100;
  Blob(h, "masks")["nbytes"] = uint64_t{18446744073709551566u};  // offset + nbytes wrapped around
  EXPECT_NE(LoadError("wrap.bank", h).find("blob 'masks' nbytes"), std::string::npos);
  Blob(h, "masks")["nbytes"] = int64_t{9223372036854775807};
  EXPECT_NE(LoadError("wrap2.bank", h).find("truncated (blob 'masks'"), std::string::npos);
  h = header_;
  Blob(h, "masks")["offset"] = -64;  // read as size_t
  EXPECT_NE(LoadError("negative_offset.bank", h).find("offset"), std::string::npos);
  h = header_;
  Blob(h, "crop_png/1")["name"] = "crop_png/x";  // std::stoi threw std::invalid_argument
  EXPECT_NE(LoadError("png.bank", h).find("crop_png/x"), std::string::npos);
}

TEST(TemplateBank, FuzzHeaderLengthPastTheEndOfTheFileIsTruncation) {
  // 24 + json_size wrapped around to 23 for json_size = 2^64 - 1: the header was parsed from a negative range.
  const std::string dir = testing::CreateTestDir();
  const std::string path = JoinPaths(dir, "wrap.bank");
  RandomBank(1, 4, 4).Save(path, false);
  std::vector<char> bytes = ReadBinaryFile(path);
  bytes.resize(64);
  std::memset(bytes.data() + 16, 0xff, 8);
  WriteBinaryFile(path, bytes.data(), bytes.size());
  try {
    TemplateBank::Load(path);
    FAIL() << "loaded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated (header of 18446744073709551615 bytes"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace gigapose
