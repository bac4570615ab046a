#include "gigapose/pipeline/template_bank.h"

#include <charconv>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/half.h"

namespace gigapose {
namespace {

constexpr char kMagic[16] = {'G', 'I', 'G', 'A', 'P', 'O', 'S', 'E', '-', 'B', 'A', 'N', 'K', 0, 0, 1};

struct BlobWriter {
  nlohmann::json table = nlohmann::json::array();
  std::vector<char> data;

  void Add(const std::string& name, const std::string& dtype, const std::vector<int64_t>& shape, const void* bytes,
           size_t nbytes) {
    while (data.size() % 64 != 0) data.push_back(0);
    table.push_back({{"name", name}, {"dtype", dtype}, {"shape", shape}, {"offset", data.size()}, {"nbytes", nbytes}});
    const char* p = static_cast<const char*>(bytes);
    data.insert(data.end(), p, p + nbytes);
  }

  void AddFloats(const std::string& name, const std::vector<float>& values, const std::vector<int64_t>& shape,
                 bool half) {
    if (half) {
      std::vector<uint16_t> h(values.size());
      for (size_t i = 0; i < values.size(); ++i) h[i] = FloatToHalf(values[i]);
      Add(name, "float16", shape, h.data(), h.size() * 2);
    } else {
      Add(name, "float32", shape, values.data(), values.size() * 4);
    }
  }
};

}  // namespace

cv::Mat TemplateBank::CropRgb(int n) const {
  GP_CHECK(n >= 0 && n < num_templates) << "template " << n << " of '" << object_name << "' is out of range [0, "
                                        << num_templates << ")";
  if (crop_png.empty() || crop_png[n].empty()) return cv::Mat();
  const cv::Mat bgr = cv::imdecode(crop_png[n], cv::IMREAD_COLOR);
  GP_CHECK(bgr.rows == kCropSize && bgr.cols == kCropSize)
      << "template crop " << n << " of '" << object_name << "' does not decode to " << kCropSize << " x " << kCropSize;
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

void TemplateBank::Check() const {
  const size_t n = static_cast<size_t>(num_templates);
  GP_CHECK(num_templates > 0) << "template bank has no templates";
  GP_CHECK(poses.size() == n && crop_from_image.size() == n && boxes.size() == n)
      << "template bank: poses/crop matrices/boxes must have " << n << " entries";
  GP_CHECK(ae_dim > 0 && ae_features.size() == n * ae_dim * 256)
      << "template bank: ae_features must be [" << n << ", " << ae_dim << ", 16, 16]";
  GP_CHECK(ist_dim > 0 && ist_features.size() == n * ist_dim * 256)
      << "template bank: ist_features must be [" << n << ", " << ist_dim << ", 16, 16]";
  GP_CHECK(masks.size() == n * kCropSize * kCropSize) << "template bank: masks must be [" << n << ", 224, 224]";
  GP_CHECK(patch_masks.size() == n * 256) << "template bank: patch_masks must be [" << n << ", 256]";
  GP_CHECK(patch_xyz.size() == n * 256 * 3) << "template bank: patch_xyz must be [" << n << ", 256, 3]";
  GP_CHECK(crop_png.empty() || crop_png.size() == n) << "template bank: crop_png must be empty or have " << n;
  template_camera.Check();
}

void TemplateBank::Save(const std::string& path, bool half_features) const {
  Check();
  const int64_t n = num_templates;
  BlobWriter blobs;
  blobs.AddFloats("ae_features", ae_features, {n, ae_dim, kPatchGrid, kPatchGrid}, half_features);
  blobs.AddFloats("ist_features", ist_features, {n, ist_dim, kPatchGrid, kPatchGrid}, half_features);
  blobs.Add("masks", "uint8", {n, kCropSize, kCropSize}, masks.data(), masks.size());
  blobs.Add("patch_masks", "uint8", {n, 256}, patch_masks.data(), patch_masks.size());
  blobs.Add("patch_xyz", "float32", {n, 256, 3}, patch_xyz.data(), patch_xyz.size() * 4);
  for (size_t i = 0; i < crop_png.size(); ++i) {
    blobs.Add("crop_png/" + std::to_string(i), "png", {static_cast<int64_t>(crop_png[i].size())}, crop_png[i].data(),
              crop_png[i].size());
  }
  nlohmann::json header;
  header["format"] = "gigapose-template-bank";
  header["version"] = kFormatVersion;
  header["object_name"] = object_name;
  header["mesh_path"] = mesh_path;
  header["mesh_hash"] = mesh_hash;
  header["mesh_units"] = mesh_units;
  header["features_id"] = features_id;
  header["features_description"] = features_description;
  header["diameter_mm"] = diameter_mm;
  header["level"] = level;
  header["template_distance_mm"] = template_distance_mm;
  header["inplane_smoothing_deg"] = inplane_smoothing_deg;
  header["inplane_smoothing_copies"] = inplane_smoothing_copies;
  header["template_camera"] = {template_camera.fx, template_camera.fy, template_camera.cx, template_camera.cy,
                               template_camera.width, template_camera.height};
  header["num_templates"] = num_templates;
  header["ae_dim"] = ae_dim;
  header["ist_dim"] = ist_dim;
  nlohmann::json poses_json = nlohmann::json::array(), crops_json = nlohmann::json::array(),
                 boxes_json = nlohmann::json::array();
  for (int i = 0; i < num_templates; ++i) {
    std::vector<double> r(9), m(9);
    for (int k = 0; k < 9; ++k) {
      r[k] = poses[i].rotation(k / 3, k % 3);
      m[k] = crop_from_image[i](k / 3, k % 3);
    }
    poses_json.push_back({{"R", r}, {"t", {poses[i].translation.x(), poses[i].translation.y(), poses[i].translation.z()}}});
    crops_json.push_back(m);
    boxes_json.push_back({boxes[i].x1, boxes[i].y1, boxes[i].x2, boxes[i].y2});
  }
  header["poses"] = poses_json;
  header["crop_from_image"] = crops_json;
  header["boxes_xyxy"] = boxes_json;
  header["blobs"] = blobs.table;
  const std::string json = header.dump();
  std::vector<char> file(kMagic, kMagic + 16);
  const uint64_t json_size = json.size();
  const char* size_bytes = reinterpret_cast<const char*>(&json_size);
  file.insert(file.end(), size_bytes, size_bytes + 8);
  file.insert(file.end(), json.begin(), json.end());
  while (file.size() % 64 != 0) file.push_back(0);
  file.insert(file.end(), blobs.data.begin(), blobs.data.end());
  WriteBinaryFile(path, file.data(), file.size());
}

namespace {

// Field readers for the header: each throws naming the file, the field and the value instead of converting an
// out-of-range number (undefined behaviour) or indexing past the end of an array.
std::string Shown(const nlohmann::json& v) {
  std::string text = v.dump();
  if (text.size() > 80) text = text.substr(0, 80) + "...";
  return text;
}

double NumberField(const nlohmann::json& v, const std::string& path, const std::string& field) {
  GP_CHECK(v.is_number()) << "template bank '" << path << "': " << field << " must be a number, got " << Shown(v);
  return v.get<double>();
}

int64_t IntegerField(const nlohmann::json& v, const std::string& path, const std::string& field, int64_t lo,
                     int64_t hi) {
  const bool ok = (v.is_number_unsigned() && v.get<uint64_t>() <= static_cast<uint64_t>(hi)) ||
                  (v.is_number_integer() && !v.is_number_unsigned() && v.get<int64_t>() >= lo &&
                   v.get<int64_t>() <= hi);
  GP_CHECK(ok) << "template bank '" << path << "': " << field << " must be an integer in [" << lo << ", " << hi
               << "], got " << Shown(v);
  return v.is_number_unsigned() ? static_cast<int64_t>(v.get<uint64_t>()) : v.get<int64_t>();
}

int IntField(const nlohmann::json& v, const std::string& path, const std::string& field) {
  return static_cast<int>(
      IntegerField(v, path, field, std::numeric_limits<int>::min(), std::numeric_limits<int>::max()));
}

// `v` must be an array of `n` numbers.
std::vector<double> NumbersField(const nlohmann::json& v, size_t n, const std::string& path,
                                 const std::string& field) {
  GP_CHECK(v.is_array() && v.size() == n) << "template bank '" << path << "': " << field << " must be " << n
                                          << " numbers, got " << Shown(v);
  std::vector<double> out;
  for (size_t i = 0; i < n; ++i) out.push_back(NumberField(v[i], path, field + "[" + std::to_string(i) + "]"));
  return out;
}

// `v` must be an array of `n` entries.
const nlohmann::json& ArrayField(const nlohmann::json& v, size_t n, const std::string& path,
                                 const std::string& field) {
  GP_CHECK(v.is_array() && v.size() == n) << "template bank '" << path << "': " << field << " must be a list of "
                                          << n << " entries, got " << (v.is_array() ? v.size() : 0) << " ("
                                          << v.type_name() << ")";
  return v;
}

// The per-template geometry of the header: poses (R, t), crop matrices M_T and boxes, one entry per template.
void ReadTemplateGeometry(const nlohmann::json& header, const std::string& path, TemplateBank* bank) {
  const size_t n = static_cast<size_t>(bank->num_templates);
  const nlohmann::json& poses = ArrayField(header.at("poses"), n, path, "poses");
  const nlohmann::json& crops = ArrayField(header.at("crop_from_image"), n, path, "crop_from_image");
  const nlohmann::json& boxes = ArrayField(header.at("boxes_xyxy"), n, path, "boxes_xyxy");
  for (size_t i = 0; i < n; ++i) {
    const std::string index = "[" + std::to_string(i) + "]";
    const std::vector<double> r = NumbersField(poses[i].at("R"), 9, path, "poses" + index + ".R");
    const std::vector<double> t = NumbersField(poses[i].at("t"), 3, path, "poses" + index + ".t");
    const std::vector<double> m = NumbersField(crops[i], 9, path, "crop_from_image" + index);
    bank->poses.push_back(RigidFromBop(r.data(), t.data()));
    Eigen::Matrix3d crop;
    for (int k = 0; k < 9; ++k) crop(k / 3, k % 3) = m[k];
    bank->crop_from_image.push_back(crop);
    const nlohmann::json& b = ArrayField(boxes[i], 4, path, "boxes_xyxy" + index);
    const std::string box = "boxes_xyxy" + index;
    bank->boxes.push_back(BoxXyxy{IntField(b[0], path, box), IntField(b[1], path, box), IntField(b[2], path, box),
                                  IntField(b[3], path, box)});
  }
}

// A float blob of `nbytes` bytes at `p`, stored as float16 or float32 (`dtype`), into `out`.
void ReadFloatBlob(const char* p, uint64_t nbytes, const std::string& dtype, const std::string& path,
                   const std::string& name, std::vector<float>* out) {
  if (dtype == "float16") {
    GP_CHECK(nbytes % 2 == 0) << "template bank '" << path << "': float16 blob '" << name
                              << "' has an odd size " << nbytes;
    out->resize(nbytes / 2);
    for (size_t i = 0; i < out->size(); ++i) {
      uint16_t h;
      std::memcpy(&h, p + 2 * i, 2);
      (*out)[i] = HalfToFloat(h);
    }
  } else {
    GP_CHECK(dtype == "float32") << "template bank '" << path << "': unknown dtype '" << dtype << "'";
    GP_CHECK(nbytes % 4 == 0) << "template bank '" << path << "': float32 blob '" << name << "' has size "
                              << nbytes << ", not a multiple of 4";
    out->resize(nbytes / 4);
    std::memcpy(out->data(), p, nbytes);
  }
}

}  // namespace

TemplateBank TemplateBank::Load(const std::string& path) {
  const std::vector<char> file = ReadBinaryFile(path);
  GP_CHECK(file.size() >= 24 && std::memcmp(file.data(), kMagic, 13) == 0)
      << "'" << path << "' is not a gigapose template bank (bad magic; make one with `gigapose onboard`)";
  const int file_version = static_cast<unsigned char>(file[15]);
  GP_CHECK(file_version == kFormatVersion) << "'" << path << "' is a template bank of format version " << file_version
                                           << ", this build reads version " << kFormatVersion
                                           << " (re-run `gigapose onboard`)";
  uint64_t json_size = 0;
  std::memcpy(&json_size, file.data() + 16, 8);
  GP_CHECK(json_size <= file.size() - 24) << "template bank '" << path << "' is truncated (header of " << json_size
                                          << " bytes, file of " << file.size() << ")";
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(file.begin() + 24, file.begin() + 24 + static_cast<std::ptrdiff_t>(json_size));
  } catch (const nlohmann::json::exception& e) {
    GP_THROW() << "template bank '" << path << "' has a corrupt header: " << e.what();
  }
  size_t data_start = 24 + json_size;
  while (data_start % 64 != 0) ++data_start;

  TemplateBank bank;
  try {
    bank.object_name = header.at("object_name");
    bank.mesh_path = header.at("mesh_path");
    bank.mesh_hash = header.at("mesh_hash");
    bank.mesh_units = header.at("mesh_units");
    bank.features_id = header.at("features_id");
    bank.features_description = header.at("features_description");
    bank.diameter_mm = NumberField(header.at("diameter_mm"), path, "diameter_mm");
    bank.level = IntField(header.at("level"), path, "level");
    bank.template_distance_mm = NumberField(header.at("template_distance_mm"), path, "template_distance_mm");
    if (header.contains("inplane_smoothing_deg")) {
      bank.inplane_smoothing_deg = NumberField(header.at("inplane_smoothing_deg"), path, "inplane_smoothing_deg");
      bank.inplane_smoothing_copies =
          IntField(header.at("inplane_smoothing_copies"), path, "inplane_smoothing_copies");
    }
    const std::vector<double> cam = NumbersField(header.at("template_camera"), 6, path, "template_camera");
    bank.template_camera = CameraIntrinsics(
        cam[0], cam[1], cam[2], cam[3],
        IntField(header.at("template_camera")[4], path, "template_camera width"),
        IntField(header.at("template_camera")[5], path, "template_camera height"));
    bank.num_templates = IntField(header.at("num_templates"), path, "num_templates");
    GP_CHECK(bank.num_templates > 0) << "template bank '" << path << "': num_templates must be positive, got "
                                     << bank.num_templates;
    bank.ae_dim = IntField(header.at("ae_dim"), path, "ae_dim");
    bank.ist_dim = IntField(header.at("ist_dim"), path, "ist_dim");
    const size_t n = static_cast<size_t>(bank.num_templates);
    ReadTemplateGeometry(header, path, &bank);
    bank.crop_png.resize(n);
    bool has_png = false;
    for (const auto& blob : header.at("blobs")) {
      const std::string name = blob.at("name"), dtype = blob.at("dtype");
      const uint64_t max = std::numeric_limits<int64_t>::max();
      const std::string field = "blob '" + name + "'";
      const uint64_t offset = static_cast<uint64_t>(IntegerField(blob.at("offset"), path, field + " offset", 0, max));
      const uint64_t nbytes = static_cast<uint64_t>(IntegerField(blob.at("nbytes"), path, field + " nbytes", 0, max));
      const uint64_t data_size = data_start <= file.size() ? file.size() - data_start : 0;
      GP_CHECK(offset <= data_size && nbytes <= data_size - offset)
          << "template bank '" << path << "' is truncated (blob '" << name << "': " << nbytes << " bytes at offset "
          << offset << ", the data has " << data_size << ")";
      const char* p = file.data() + data_start + offset;
      auto floats = [&](std::vector<float>* out) { ReadFloatBlob(p, nbytes, dtype, path, name, out); };
      if (name == "ae_features") {
        floats(&bank.ae_features);
      } else if (name == "ist_features") {
        floats(&bank.ist_features);
      } else if (name == "patch_xyz") {
        floats(&bank.patch_xyz);
      } else if (name == "masks") {
        bank.masks.assign(p, p + nbytes);
      } else if (name == "patch_masks") {
        bank.patch_masks.assign(p, p + nbytes);
      } else if (name.rfind("crop_png/", 0) == 0) {
        int index = -1;
        const char* first = name.data() + 9;
        const char* last = name.data() + name.size();
        const auto [ptr, ec] = std::from_chars(first, last, index);
        GP_CHECK(ec == std::errc() && ptr == last && first != last && index >= 0 && index < bank.num_templates)
            << "template bank '" << path << "': bad blob " << name;
        bank.crop_png[index].assign(p, p + nbytes);
        has_png = true;
      }
    }
    if (!has_png) bank.crop_png.clear();
  } catch (const nlohmann::json::exception& e) {
    GP_THROW() << "template bank '" << path << "' has a malformed header: " << e.what();
  }
  try {
    bank.Check();
  } catch (const Error& e) {
    GP_THROW() << "template bank '" << path << "' is inconsistent: " << e.what();
  }
  return bank;
}

}  // namespace gigapose
