#include "gigapose/bop/detections.h"

#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"

namespace gigapose {

CocoRle EncodeRle(const cv::Mat& mask) {
  GP_CHECK(mask.type() == CV_8U) << "EncodeRle: mask must be CV_8U, got type " << mask.type();
  CocoRle rle;
  rle.height = mask.rows;
  rle.width = mask.cols;
  uint8_t previous = 0;
  uint32_t run = 0;
  for (int x = 0; x < mask.cols; ++x) {
    for (int y = 0; y < mask.rows; ++y) {
      const uint8_t v = mask.at<uint8_t>(y, x) != 0;
      if (v != previous) {
        rle.counts.push_back(run);
        run = 0;
        previous = v;
      }
      ++run;
    }
  }
  rle.counts.push_back(run);
  return rle;
}

cv::Mat DecodeRle(const CocoRle& rle) {
  GP_CHECK(rle.height >= 0 && rle.width >= 0) << "RLE: bad size " << rle.height << "x" << rle.width;
  cv::Mat mask = cv::Mat::zeros(rle.height, rle.width, CV_8U);
  const int64_t total = static_cast<int64_t>(rle.height) * rle.width;
  int64_t pos = 0;
  uint8_t value = 0;
  for (uint32_t run : rle.counts) {
    GP_CHECK(pos + run <= total) << "RLE: runs sum to more than h*w = " << total;
    if (value) {
      for (int64_t i = pos; i < pos + run; ++i) mask.at<uint8_t>(static_cast<int>(i % rle.height),
                                                                 static_cast<int>(i / rle.height)) = 1;
    }
    pos += run;
    value = !value;
  }
  GP_CHECK(pos == total) << "RLE: runs sum to " << pos << ", expected h*w = " << total;
  return mask;
}

int64_t RleArea(const CocoRle& rle) {
  int64_t area = 0;
  for (size_t i = 1; i < rle.counts.size(); i += 2) area += rle.counts[i];
  return area;
}

std::string RleCountsToString(const std::vector<uint32_t>& counts) {
  std::string s;
  for (size_t i = 0; i < counts.size(); ++i) {
    int64_t x = counts[i];
    if (i > 2) x -= static_cast<int64_t>(counts[i - 2]);
    bool more = true;
    while (more) {
      int64_t c = x & 0x1f;
      x >>= 5;  // arithmetic shift, as the C code on long
      more = (c & 0x10) ? x != -1 : x != 0;
      if (more) c |= 0x20;
      s.push_back(static_cast<char>(c + 48));
    }
  }
  return s;
}

std::vector<uint32_t> RleCountsFromString(const std::string& text, const std::string& context) {
  std::vector<uint32_t> counts;
  size_t p = 0;
  while (p < text.size()) {
    int64_t x = 0;
    int k = 0;
    bool more = true;
    while (more) {
      GP_CHECK(p < text.size()) << context << ": truncated compressed RLE string";
      // 7 characters carry 35 bits, enough for any 32-bit run or difference of runs (and keep the shifts below
      // within int64_t).
      GP_CHECK(k < 7) << context << ": compressed RLE run at character " << p
                      << " is longer than 7 characters (more than 32 bits)";
      const int64_t c = static_cast<int64_t>(static_cast<unsigned char>(text[p])) - 48;
      GP_CHECK(c >= 0 && c < 64) << context << ": invalid character '" << text[p] << "' in compressed RLE string";
      x |= (c & 0x1f) << (5 * k);
      more = (c & 0x20) != 0;
      ++p;
      ++k;
      if (!more && (c & 0x10)) x |= -(int64_t{1} << (5 * k));
    }
    if (counts.size() > 2) x += static_cast<int64_t>(counts[counts.size() - 2]);
    GP_CHECK(x >= 0 && x <= 0xffffffffLL) << context << ": compressed RLE decodes to an invalid run " << x;
    counts.push_back(static_cast<uint32_t>(x));
  }
  return counts;
}

namespace {

// The largest mask side accepted (16384^2 pixels = 256 MiB once decoded; BOP images are at most a few thousand
// pixels wide): a larger `size` is a corrupt file, not a mask to allocate.
constexpr int64_t kMaxMaskSide = 16384;

// `v` as an integer in [lo, hi]: a JSON integer, or a number with an integral value (as some writers print 3.0).
// Throws naming `where` and `field` otherwise (out of range, fractional, not a number).
int64_t IntegerField(const nlohmann::json& v, const std::string& where, const char* field, int64_t lo, int64_t hi) {
  bool ok = false;
  int64_t value = 0;
  if (v.is_number_unsigned()) {
    const uint64_t u = v.get<uint64_t>();
    ok = u <= static_cast<uint64_t>(hi);
    value = ok ? static_cast<int64_t>(u) : 0;
  } else if (v.is_number_integer()) {
    value = v.get<int64_t>();
    ok = value >= lo && value <= hi;
  } else if (v.is_number_float()) {
    const double d = v.get<double>();
    ok = std::isfinite(d) && d == std::floor(d) && d >= static_cast<double>(lo) && d <= static_cast<double>(hi);
    value = ok ? static_cast<int64_t>(d) : 0;
  }
  GP_CHECK(ok) << where << ": " << field << " must be an integer in [" << lo << ", " << hi << "], got "
               << v.dump().substr(0, 100);
  return value;
}

int IntField(const nlohmann::json& v, const std::string& where, const char* field) {
  return static_cast<int>(
      IntegerField(v, where, field, std::numeric_limits<int>::min(), std::numeric_limits<int>::max()));
}

}  // namespace

DetectionsReadReport ReadDetections(const std::string& path) {
  GP_CHECK(FileExists(path)) << "detections file '" << path << "' does not exist";
  const nlohmann::json json = ReadJsonFile(path);
  GP_CHECK(json.is_array()) << "'" << path << "' must be a JSON list of detections";
  DetectionsReadReport report;
  for (size_t i = 0; i < json.size(); ++i) {
    const nlohmann::json& entry = json[i];
    const std::string where = "'" + path + "' entry " + std::to_string(i);
    BopDetection d;
    d.index = static_cast<int>(i);
    try {
      d.scene_id = IntField(entry.at("scene_id"), where, "scene_id");
      d.image_id = entry.contains("image_id") ? IntField(entry.at("image_id"), where, "image_id")
                                              : IntField(entry.at("im_id"), where, "im_id");
      d.category_id = entry.contains("category_id") ? IntField(entry.at("category_id"), where, "category_id")
                                                    : IntField(entry.at("obj_id"), where, "obj_id");
      d.score = entry.value("score", 1.0);
      if (entry.contains("time") && entry.at("time").is_number()) d.time = entry.at("time").get<double>();
      if (entry.contains("bbox")) {
        const auto& b = entry.at("bbox");
        GP_CHECK(b.is_array() && b.size() == 4) << where << ": bbox must be [x, y, w, h], got " << b.dump();
        for (int k = 0; k < 4; ++k) d.bbox[k] = b[k].get<double>();
      }
      if (entry.contains("segmentation") && !entry.at("segmentation").is_null()) {
        const auto& seg = entry.at("segmentation");
        GP_CHECK(seg.is_object() && seg.contains("size") && seg.contains("counts"))
            << where << ": segmentation must be a COCO RLE {size: [h, w], counts}, got " << seg.dump().substr(0, 200);
        const auto& size = seg.at("size");
        GP_CHECK(size.is_array() && size.size() == 2) << where << ": segmentation size must be [h, w]";
        d.segmentation.height = static_cast<int>(IntegerField(size[0], where, "segmentation height", 0, kMaxMaskSide));
        d.segmentation.width = static_cast<int>(IntegerField(size[1], where, "segmentation width", 0, kMaxMaskSide));
        const auto& counts = seg.at("counts");
        if (counts.is_string()) {
          d.segmentation.counts = RleCountsFromString(counts.get<std::string>(), where);
        } else {
          GP_CHECK(counts.is_array()) << where << ": segmentation counts must be a list or a string";
          for (const auto& c : counts) {
            d.segmentation.counts.push_back(
                static_cast<uint32_t>(IntegerField(c, where, "an RLE count", 0, 0xffffffffLL)));
          }
        }
        int64_t sum = 0;
        for (uint32_t c : d.segmentation.counts) sum += c;
        GP_CHECK(sum == static_cast<int64_t>(d.segmentation.height) * d.segmentation.width)
            << where << ": RLE runs sum to " << sum << ", expected " << d.segmentation.height << "x"
            << d.segmentation.width;
        d.has_segmentation = true;
        if (RleArea(d.segmentation) == 0) {
          ++report.empty_masks;
          report.warnings.push_back(where + " (scene " + std::to_string(d.scene_id) + ", image " +
                                    std::to_string(d.image_id) + ", obj " + std::to_string(d.category_id) +
                                    "): empty segmentation mask");
          GP_LOG(WARNING) << report.warnings.back();
        }
      }
    } catch (const nlohmann::json::exception& e) {
      GP_THROW() << where << ": malformed detection: " << e.what();
    }
    report.detections.push_back(d);
  }
  return report;
}

void WriteDetections(const std::string& path, const std::vector<BopDetection>& detections, bool compressed_rle) {
  nlohmann::json list = nlohmann::json::array();
  for (const BopDetection& d : detections) {
    nlohmann::json e;
    e["scene_id"] = d.scene_id;
    e["image_id"] = d.image_id;
    e["category_id"] = d.category_id;
    e["bbox"] = {d.bbox[0], d.bbox[1], d.bbox[2], d.bbox[3]};
    e["score"] = d.score;
    e["time"] = d.time;
    if (d.has_segmentation) {
      nlohmann::json seg;
      seg["size"] = {d.segmentation.height, d.segmentation.width};
      if (compressed_rle) seg["counts"] = RleCountsToString(d.segmentation.counts);
      else seg["counts"] = d.segmentation.counts;
      e["segmentation"] = seg;
    }
    list.push_back(e);
  }
  WriteJsonFile(path, list);
}

}  // namespace gigapose
