#include "gigapose/exe/cli_io.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {
namespace {

std::vector<double> SplitNumbers(const std::string& text, char separator) {
  std::vector<double> values;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, separator)) {
    size_t used = 0;
    double value = 0;
    try {
      value = std::stod(item, &used);
    } catch (const std::invalid_argument&) {
      GP_THROW() << "'" << item << "' in '" << text << "' is not a number";
    } catch (const std::out_of_range&) {
      GP_THROW() << "'" << item << "' in '" << text << "' is out of the range of a double";
    }
    GP_CHECK(used == item.size()) << "'" << item << "' in '" << text << "' is not a number";
    GP_CHECK(std::isfinite(value)) << "'" << item << "' in '" << text << "' is not a finite number";
    values.push_back(value);
  }
  return values;
}

}  // namespace

CameraIntrinsics ParseCamera(const std::string& spec, int width, int height) {
  CameraIntrinsics camera;
  if (spec.find(".json") == std::string::npos) {
    const std::vector<double> v = SplitNumbers(spec, ',');
    GP_CHECK(v.size() == 4) << "camera '" << spec << "' must be fx,fy,cx,cy (4 numbers) or a JSON file";
    camera = CameraIntrinsics(v[0], v[1], v[2], v[3], width, height);
  } else {
    std::string path = spec, key;
    const size_t colon = spec.rfind(':');
    if (colon != std::string::npos && colon > spec.rfind(".json")) {
      path = spec.substr(0, colon);
      key = spec.substr(colon + 1);
    }
    const nlohmann::json json = ReadJsonFile(path);
    try {
      if (json.contains("fx")) {
        camera = CameraFromCameraJson(json, "'" + path + "'", width, height);
      } else if (json.contains("cam_K")) {
        camera = CameraFromCamK(json, "'" + path + "'", width, height);
      } else {
        GP_CHECK(json.is_object() && !json.empty()) << "'" << path << "' holds no camera";
        if (key.empty()) {
          GP_CHECK(json.size() == 1) << "'" << path << "' has " << json.size()
                                     << " entries: name one as FILE:IM_ID";
          key = json.begin().key();
        }
        GP_CHECK(json.contains(key)) << "'" << path << "' has no entry '" << key << "'";
        camera = CameraFromCamK(json.at(key), "'" + path + "' entry " + key, width, height);
      }
    } catch (const nlohmann::json::exception& e) {
      GP_THROW() << "'" << path << "' is not a camera file: " << e.what();
    }
  }
  if (width > 0) camera.width = width;
  if (height > 0) camera.height = height;
  try {
    camera.Check();
  } catch (const Error& e) {
    GP_THROW() << "camera '" << spec << "': " << e.what();
  }
  return camera;
}

cv::Rect2d ParseBoxXywh(const std::string& text) {
  const std::vector<double> v = SplitNumbers(text, ',');
  GP_CHECK(v.size() == 4) << "box '" << text << "' must be x,y,w,h (4 numbers)";
  GP_CHECK(v[2] > 0 && v[3] > 0) << "box '" << text << "' must have a positive width and height";
  return cv::Rect2d(v[0], v[1], v[2], v[3]);
}

void AddPrecisionFlags(CLI::App* app, NetworkOptions* network) {
  app->add_flag("--bf16", network->bf16, "run the networks in bfloat16 (oneDNN; faster on CPUs with AVX512-BF16/AMX)");
  app->add_flag("--force-fp32", network->force_fp32,
                "run the networks in float32 even if the weight file records bf16 as its precision");
  app->add_flag("--nchw", [network](int64_t) { network->channels_last = false; },
                "run the convolutions in PyTorch's default NCHW layout instead of channels-last (same outputs, "
                "slower on the CPU; for comparison)");
  app->add_flag("--torch-linear", [network](int64_t) { network->dnnl_linear = false; },
                "run float32 linear layers through LibTorch's BLAS (OpenBLAS) instead of oneDNN's sgemm (for "
                "comparison)");
  app->add_flag("--no-inter-op", [network](int64_t) { network->inter_op = false; },
                "run every network forward on the calling thread over all threads, instead of small forwards side by "
                "side on single-threaded workers (the same results; slower on quiet cores, faster on cores busy with other "
                "work, such as a build)");
}

void AddRegistryFlags(CLI::App* app, OptionRegistry* registry, const std::vector<std::string>& prefixes,
                      bool dashed_aliases) {
  for (const OptionRegistry::Entry& entry : registry->entries()) {
    bool wanted = prefixes.empty();
    for (const std::string& p : prefixes) wanted = wanted || entry.name.rfind(p, 0) == 0;
    if (!wanted) continue;
    const std::string name = entry.name;
    const size_t dot = name.rfind('.');
    std::string dashed = dot == std::string::npos ? name : name.substr(dot + 1);
    std::replace(dashed.begin(), dashed.end(), '_', '-');
    const std::string flags = dashed_aliases && dashed != name ? "--" + dashed + ",--" + name : "--" + name;
    const bool is_bool = entry.type == "bool";
    CLI::Option* option = app->add_option_function<std::string>(
        flags,
        [registry, name, is_bool](const std::string& value) {
          registry->Set(name, is_bool && value.empty() ? "true" : value);
        },
        entry.help + " (default: " + entry.get().dump() + ")");
    option->type_name(is_bool                 ? "BOOL"
                      : entry.type == "int"   ? "INT"
                      : entry.type == "float" ? "NUMBER"
                                              : "TEXT");
    if (is_bool) option->expected(0, 1);  // a bare flag: an empty value, "true" above
  }
}

}  // namespace gigapose
