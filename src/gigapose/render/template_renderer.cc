#include "gigapose/render/template_renderer.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <system_error>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/geometry/template_poses.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"

namespace gigapose {

namespace fs = std::filesystem;

void TemplateRenderOptions::Check() const {
  GP_CHECK(level >= 0 && level <= 2) << "TemplateRenderOptions.level must be 0, 1 or 2, got " << level;
  GP_CHECK(distance_mm > 0 && std::isfinite(distance_mm))
      << "TemplateRenderOptions.distance_mm must be positive, got " << distance_mm;
  camera.Check();
  GP_CHECK(camera.width > 0 && camera.height > 0)
      << "TemplateRenderOptions.camera needs an image size, got " << camera.width << "x" << camera.height;
  egl.Check();
}

TemplateSet RenderTemplateViews(const TriangleMesh& mesh, const TemplateRenderOptions& options,
                                const TemplateViewConsumer& consume) {
  options.Check();
  mesh.Check();
  RendererOptions renderer_options;
  renderer_options.width = options.camera.width;
  renderer_options.height = options.camera.height;
  renderer_options.lighting = options.lighting;
  renderer_options.background_color = options.background_color;
  renderer_options.egl = options.egl;
  renderer_options.lean_shaders = true;  // only colour and depth are read
  auto renderer = Renderer::Create(renderer_options);
  constexpr int kMeshId = 0;
  renderer->AddMesh(kMeshId, mesh);

  TemplateSet result;
  result.level = options.level;
  result.distance_mm = options.distance_mm;
  result.camera = options.camera;
  result.mesh_path = mesh.source_path;
  const std::vector<Rigid3d> poses = TemplatePoses(options.level, options.distance_mm);
  // Only what a template needs: RGBA (alpha 255 exactly where the object is drawn) and depth.
  RenderRequest request;
  request.instance_masks = false;
  request.instance_ids = false;
  request.rgb = false;
  request.rgba = true;
  for (size_t i = 0; i < poses.size(); ++i) {
    RenderResult r = renderer->Render({{kMeshId, poses[i]}}, options.camera, request);
    TemplateView view;
    view.rgba = std::move(r.rgba);
    view.depth = std::move(r.depth);
    view.cam_from_obj = poses[i];
    consume(static_cast<int>(i), std::move(view));
  }
  return result;
}

TemplateSet RenderTemplates(const TriangleMesh& mesh, const TemplateRenderOptions& options,
                            const TemplateProgress& progress) {
  std::vector<TemplateView> views;
  const int total = NumTemplateViews(options.level);
  TemplateSet result = RenderTemplateViews(mesh, options, [&](int, TemplateView&& view) {
    views.push_back(std::move(view));
    if (progress) progress(static_cast<int>(views.size()), total);
  });
  result.views = std::move(views);
  return result;
}

CropTransform TemplateCropTransform(const cv::Mat& rgba, int target_size) {
  GP_CHECK(rgba.type() == CV_8UC4) << "CropTemplate: expected an RGBA CV_8UC4 image, got OpenCV type "
                                   << rgba.type();
  // PIL getbbox on the RGBA: outside the mask every band is 0 (black transparent background), so the
  // box of any non-zero band is the box of alpha > 0.
  cv::Mat alpha;
  cv::extractChannel(rgba, alpha, 3);
  BoxXyxy box = TightBox(alpha);
  if (box.empty()) {
    GP_LOG(WARNING) << "CropTemplate: empty template (no alpha > 0); using the full image as the reference does";
    box = BoxXyxy{0, 0, rgba.cols, rgba.rows};
  }
  return ComputeCropResizePad(box, target_size);
}

TemplateCrop CropTemplate(const cv::Mat& rgba, int target_size) {
  TemplateCrop crop;
  crop.transform = TemplateCropTransform(rgba, target_size);
  crop.rgba = ApplyCropResizePad(rgba, crop.transform);
  return crop;
}

namespace {

// ApplyCropResizePad's source of each output row (or column, with the box's x range): stage 4's nearest resize by
// size over the letterboxed canvas, then stages 2-3 (padding offset, nearest resize by the scale factor, box
// origin); -1 for padding. `canvas` is the padded canvas extent, `offset` the padding before the resized crop.
std::vector<int> CropSourceLine(int target, int canvas, int offset, int resized, int box_start, int box_size,
                                float scale) {
  std::vector<int> source(target, -1);
  for (int i = 0; i < target; ++i) {
    const int c = NearestSourceIndex(i, canvas, target, -1) - offset;
    if (c >= 0 && c < resized) source[i] = box_start + NearestSourceIndex(c, box_size, resized, scale);
  }
  return source;
}

}  // namespace

cv::Mat CropSourceIndex(const CropTransform& t, const cv::Size& image_size) {
  // ApplyCropResizePad is separable: output (y, x) copies image (rows[y], cols[x]), or 0 if either is padding or
  // outside the image (template_renderer_test holds this equal to ApplyCropResizePad on an index image).
  GP_CHECK(!t.box.empty()) << "CropSourceIndex: empty box";
  const bool padded = t.resized_width != t.resized_height;
  const int canvas_w = padded ? std::max(t.target_size, t.resized_width) : t.resized_width;
  const int canvas_h = padded ? std::max(t.target_size, t.resized_height) : t.resized_height;
  const std::vector<int> rows =
      CropSourceLine(t.target_size, canvas_h, t.pad_top, t.resized_height, t.box.y1, t.box.height(), t.scale);
  const std::vector<int> cols =
      CropSourceLine(t.target_size, canvas_w, t.pad_left, t.resized_width, t.box.x1, t.box.width(), t.scale);
  cv::Mat source(t.target_size, t.target_size, CV_32SC1);
  for (int y = 0; y < t.target_size; ++y) {
    int32_t* out = source.ptr<int32_t>(y);
    const bool row_inside = rows[y] >= 0 && rows[y] < image_size.height;
    for (int x = 0; x < t.target_size; ++x) {
      const bool inside = row_inside && cols[x] >= 0 && cols[x] < image_size.width;
      out[x] = inside ? rows[y] * image_size.width + cols[x] : -1;
    }
  }
  return source;
}

cv::Mat GatherPixels(const cv::Mat& image, const cv::Mat& source) {
  GP_CHECK(source.type() == CV_32SC1) << "GatherPixels: source must be CV_32S, got OpenCV type " << source.type();
  GP_CHECK(image.isContinuous()) << "GatherPixels: the image must be continuous";
  const size_t pixel_bytes = image.elemSize();
  const int64_t num_pixels = static_cast<int64_t>(image.rows) * image.cols;
  cv::Mat out(source.size(), image.type());
  for (int y = 0; y < source.rows; ++y) {
    const int32_t* s = source.ptr<int32_t>(y);
    uchar* o = out.ptr<uchar>(y);
    for (int x = 0; x < source.cols; ++x, o += pixel_bytes) {
      GP_CHECK(s[x] < num_pixels) << "GatherPixels: source index " << s[x] << " outside the " << image.cols << "x"
                                  << image.rows << " image";
      if (s[x] < 0) {
        std::fill_n(o, pixel_bytes, uchar{0});
      } else {
        std::copy_n(image.data + static_cast<size_t>(s[x]) * pixel_bytes, pixel_bytes, o);
      }
    }
  }
  return out;
}

namespace {

void WritePng(const std::string& path, const cv::Mat& image_rgb_or_gray) {
  cv::Mat bgr;
  if (image_rgb_or_gray.channels() == 4) {
    cv::cvtColor(image_rgb_or_gray, bgr, cv::COLOR_RGBA2BGRA);
  } else if (image_rgb_or_gray.channels() == 3) {
    cv::cvtColor(image_rgb_or_gray, bgr, cv::COLOR_RGB2BGR);
  } else {
    bgr = image_rgb_or_gray;
  }
  std::vector<uchar> bytes;
  GP_CHECK(cv::imencode(".png", bgr, bytes)) << "could not encode PNG " << path;
  WriteBinaryFile(path, bytes.data(), bytes.size());
}

cv::Mat ReadPng(const std::string& path, int flags) {
  GP_CHECK(FileExists(path)) << "template file " << path << " does not exist";
  cv::Mat image = cv::imread(path, flags);
  GP_CHECK(!image.empty()) << "could not read image " << path;
  return image;
}

std::string ViewName(size_t view, const char* suffix) {
  char name[64];
  std::snprintf(name, sizeof(name), "%06zu%s", view, suffix);
  return name;
}

nlohmann::json RowMajor(const Eigen::Matrix3d& m) {
  nlohmann::json values = nlohmann::json::array();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) values.push_back(m(r, c));
  return values;
}

bool DirIsEmpty(const std::string& dir) {
  std::error_code ec;
  return fs::is_empty(dir, ec) && !ec;
}

}  // namespace

void SaveTemplates(const std::string& dir, const TemplateSet& templates, const TemplateSaveOptions& options) {
  GP_CHECK(!dir.empty()) << "SaveTemplates: empty output directory name";
  GP_CHECK(!templates.views.empty()) << "SaveTemplates: no template views to write to " << dir;
  const bool exists = fs::exists(dir);
  GP_CHECK(!exists || fs::is_directory(dir)) << "SaveTemplates: " << dir << " exists and is not a directory";
  GP_CHECK(!exists || options.overwrite || DirIsEmpty(dir))
      << "SaveTemplates: output directory " << dir << " already exists and is not empty (choose another or overwrite)";

  fs::path target = fs::absolute(fs::path(dir).lexically_normal());
  if (target.filename().empty()) target = target.parent_path();
  const fs::path parent = target.parent_path();
  CreateDirs(parent.string());
  const std::string tag = std::to_string(::getpid());
  const fs::path temp = parent / ("." + target.filename().string() + ".partial-" + tag);
  const fs::path old = parent / ("." + target.filename().string() + ".old-" + tag);
  std::error_code ec;
  fs::remove_all(temp, ec);
  try {
    CreateDirs(temp.string());
    nlohmann::json views = nlohmann::json::array();
    nlohmann::json crops = nlohmann::json::array();
    if (options.crops) CreateDirs((temp / "crops").string());
    for (size_t i = 0; i < templates.views.size(); ++i) {
      const TemplateView& view = templates.views[i];
      GP_CHECK(view.rgba.type() == CV_8UC4 && view.depth.type() == CV_32F)
          << "SaveTemplates: view " << i << " must be RGBA CV_8UC4 + depth CV_32F";
      WritePng((temp / ViewName(i, ".png")).string(), view.rgba);
      cv::Mat depth16;
      // bop_toolkit save_depth: np.round(depth).astype(uint16); clip to the uint16 range first.
      cv::Mat clipped = cv::min(cv::max(view.depth, 0.0), 65535.0);
      clipped.convertTo(depth16, CV_16U);  // convertTo rounds to nearest
      WritePng((temp / ViewName(i, "_depth.png")).string(), depth16);
      const Eigen::Vector3d& t = view.cam_from_obj.translation;
      views.push_back({{"view", i}, {"R", RowMajor(view.cam_from_obj.rotation)}, {"t", {t.x(), t.y(), t.z()}}});
      if (options.crops) {
        const TemplateCrop crop = CropTemplate(view.rgba);
        WritePng((temp / "crops" / ViewName(i, ".png")).string(), crop.rgba);
        const BoxXyxy& b = crop.transform.box;
        crops.push_back({{"view", i},
                         {"box_xyxy", {b.x1, b.y1, b.x2, b.y2}},
                         {"M", RowMajor(crop.transform.crop_from_image)}});
      }
    }
    nlohmann::json info;
    info["format"] = "gigapose-templates-v1";
    info["level"] = templates.level;
    info["distance_mm"] = templates.distance_mm;
    info["num_views"] = templates.views.size();
    info["width"] = templates.camera.width;
    info["height"] = templates.camera.height;
    info["K"] = RowMajor(templates.camera.K());
    info["mesh"] = templates.mesh_path;
    info["depth_unit"] = "mm";
    info["views"] = views;
    WriteJsonFile((temp / "poses.json").string(), info);
    if (options.crops) {
      WriteJsonFile((temp / "crops.json").string(),
                    {{"target_size", 224}, {"note", "M maps template image pixels to crop pixels"}, {"crops", crops}});
    }
    if (exists) {
      fs::rename(target, old);
      fs::rename(temp, target);
      fs::remove_all(old, ec);
    } else {
      fs::rename(temp, target);
    }
  } catch (const fs::filesystem_error& e) {
    fs::remove_all(temp, ec);
    GP_THROW() << "SaveTemplates: could not write " << dir << ": " << e.what();
  } catch (...) {
    fs::remove_all(temp, ec);
    throw;
  }
}

TemplateSet LoadTemplates(const std::string& dir) {
  const std::string info_path = JoinPaths(dir, "poses.json");
  GP_CHECK(FileExists(info_path)) << "template directory " << dir << " has no poses.json";
  const nlohmann::json info = ReadJsonFile(info_path);
  TemplateSet result;
  try {
    GP_CHECK(info.at("format") == "gigapose-templates-v1")
        << info_path << ": unknown format " << info.at("format").dump();
    result.level = info.at("level").get<int>();
    result.distance_mm = info.at("distance_mm").get<double>();
    result.mesh_path = info.value("mesh", std::string());
    const auto k = info.at("K").get<std::vector<double>>();
    GP_CHECK(k.size() == 9) << info_path << ": K must have 9 values";
    result.camera = CameraIntrinsics(k[0], k[4], k[2], k[5], info.at("width").get<int>(), info.at("height").get<int>());
    for (const auto& entry : info.at("views")) {
      const auto r = entry.at("R").get<std::vector<double>>();
      const auto t = entry.at("t").get<std::vector<double>>();
      GP_CHECK(r.size() == 9 && t.size() == 3) << info_path << ": bad pose of view " << entry.at("view");
      TemplateView view;
      view.cam_from_obj = RigidFromBop(r.data(), t.data());
      const size_t i = result.views.size();
      cv::Mat bgra = ReadPng(JoinPaths(dir, ViewName(i, ".png")), cv::IMREAD_UNCHANGED);
      GP_CHECK(bgra.type() == CV_8UC4) << JoinPaths(dir, ViewName(i, ".png")) << " is not an 8-bit RGBA PNG";
      cv::cvtColor(bgra, view.rgba, cv::COLOR_BGRA2RGBA);
      cv::Mat depth16 = ReadPng(JoinPaths(dir, ViewName(i, "_depth.png")), cv::IMREAD_UNCHANGED);
      GP_CHECK(depth16.type() == CV_16U) << JoinPaths(dir, ViewName(i, "_depth.png")) << " is not a uint16 PNG";
      depth16.convertTo(view.depth, CV_32F);
      result.views.push_back(std::move(view));
    }
    GP_CHECK(result.views.size() == info.at("num_views").get<size_t>())
        << info_path << ": num_views " << info.at("num_views") << " but " << result.views.size() << " views";
  } catch (const nlohmann::json::exception& e) {
    GP_THROW() << info_path << ": malformed template index: " << e.what();
  }
  return result;
}

void WriteContactSheet(const std::string& path, const std::vector<cv::Mat>& crops_rgba, int cell_size, int columns) {
  GP_CHECK(!crops_rgba.empty()) << "WriteContactSheet: no crops for " << path;
  GP_CHECK(cell_size >= 16 && columns >= 1) << "WriteContactSheet: bad cell size " << cell_size << " or columns "
                                            << columns;
  const int n = static_cast<int>(crops_rgba.size());
  const int cols = std::min(columns, n);
  const int rows = (n + cols - 1) / cols;
  const cv::Vec3f grey(48, 48, 48);
  cv::Mat sheet(rows * cell_size, cols * cell_size, CV_8UC3, cv::Scalar(20, 20, 20));
  for (int i = 0; i < n; ++i) {
    GP_CHECK(crops_rgba[i].type() == CV_8UC4) << "WriteContactSheet: crop " << i << " is not RGBA CV_8UC4";
    cv::Mat cell;
    cv::resize(crops_rgba[i], cell, cv::Size(cell_size - 2, cell_size - 2), 0, 0, cv::INTER_AREA);
    cv::Mat composed(cell.size(), CV_8UC3);
    for (int y = 0; y < cell.rows; ++y)
      for (int x = 0; x < cell.cols; ++x) {
        const cv::Vec4b p = cell.at<cv::Vec4b>(y, x);
        const float a = p[3] / 255.0f;
        for (int k = 0; k < 3; ++k) composed.at<cv::Vec3b>(y, x)[k] = cv::saturate_cast<uchar>(a * p[k] + (1 - a) * grey[k]);
      }
    const int cx = (i % cols) * cell_size + 1, cy = (i / cols) * cell_size + 1;
    composed.copyTo(sheet(cv::Rect(cx, cy, composed.cols, composed.rows)));
    const double font_scale = cell_size / 256.0;
    cv::putText(sheet, std::to_string(i), cv::Point(cx + 3, cy + static_cast<int>(22 * font_scale) + 3),
                cv::FONT_HERSHEY_SIMPLEX, font_scale, cv::Scalar(255, 255, 0), 1, cv::LINE_AA);
  }
  WritePng(path, sheet);
}

}  // namespace gigapose
