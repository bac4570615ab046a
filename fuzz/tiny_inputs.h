#pragma once

// The smallest valid template bank and weight files, made with the library: the binary seeds of fuzz/corpus/
// (make_seeds.cc) and the fixed parts the structure-aware targets wrap around their input (the blob area of a
// bank, the tensor records of a weight file).

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "gigapose/geometry/crop.h"
#include "gigapose/geometry/template_poses.h"
#include "gigapose/pipeline/template_bank.h"

namespace gigapose::fuzz {

// One template, ae_dim = ist_dim = 1, one 4-byte "PNG".
inline TemplateBank TinyBank() {
  TemplateBank bank;
  bank.object_name = "tiny";
  bank.mesh_path = "tiny.ply";
  bank.mesh_hash = "0123456789abcdef";
  bank.features_id = "oracle";
  bank.features_description = "fuzz seed";
  bank.diameter_mm = 10;
  bank.template_camera = TemplateCamera();
  bank.num_templates = 1;
  bank.ae_dim = 1;
  bank.ist_dim = 1;
  bank.poses.push_back(TemplatePoses(1)[0]);
  bank.boxes.push_back(BoxXyxy{300, 220, 340, 260});
  bank.crop_from_image.push_back(ComputeCropResizePad(bank.boxes[0]).crop_from_image);
  for (int i = 0; i < 256; ++i) bank.ae_features.push_back(i % 2 ? 1.0f : -1.0f);
  for (int i = 0; i < 256; ++i) bank.ist_features.push_back(0.5f);
  bank.masks.assign(224 * 224, 0);  // one 224 x 224 crop mask
  for (int i = 0; i < 256; ++i) bank.patch_masks.push_back(i % 3 == 0);
  for (int i = 0; i < 256 * 3; ++i) bank.patch_xyz.push_back(static_cast<float>(i % 5));
  bank.crop_png.push_back({0x89, 'P', 'N', 'G'});
  return bank;
}

// Splits a saved bank file into its JSON header and its blob area (what follows the 64-byte aligned header).
inline void SplitBankFile(const std::vector<char>& file, std::string* header, std::vector<char>* blobs) {
  uint64_t json_size = 0;
  std::memcpy(&json_size, file.data() + 16, 8);
  header->assign(file.begin() + 24, file.begin() + 24 + static_cast<std::ptrdiff_t>(json_size));
  size_t start = 24 + json_size;
  while (start % 64 != 0) ++start;
  blobs->assign(file.begin() + static_cast<std::ptrdiff_t>(start), file.end());
}

// A bank file around `header` (magic, its length, the header, padding, `blobs`), as TemplateBank::Save lays it out.
inline std::vector<char> AssembleBankFile(const std::string& header, const std::vector<char>& blobs) {
  const char magic[16] = {'G', 'I', 'G', 'A', 'P', 'O', 'S', 'E', '-', 'B', 'A', 'N', 'K', 0, 0, 1};
  std::vector<char> file(magic, magic + 16);
  const uint64_t size = header.size();
  file.insert(file.end(), reinterpret_cast<const char*>(&size), reinterpret_cast<const char*>(&size) + 8);
  file.insert(file.end(), header.begin(), header.end());
  while (file.size() % 64 != 0) file.push_back(0);
  file.insert(file.end(), blobs.begin(), blobs.end());
  return file;
}

}  // namespace gigapose::fuzz
