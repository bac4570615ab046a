#include "gigapose/pipeline/onboarding.h"

#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/geometry/template_poses.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/nn/preprocess.h"
#include "gigapose/pipeline/rotated_crop.h"
#include "gigapose/retrieval/local_similarity.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/progress_bar.h"
#include "gigapose/util/timer.h"

namespace gigapose {

void OnboardingOptions::Check() const {
  render.Check();
  GP_CHECK(batch_size > 0) << "onboarding batch_size must be positive, got " << batch_size;
  GP_CHECK(inplane_smoothing_deg >= 0 && inplane_smoothing_deg < 90)
      << "onboarding inplane_smoothing_deg must be in [0, 90), got " << inplane_smoothing_deg;
  GP_CHECK(inplane_smoothing_copies >= 1 && inplane_smoothing_copies <= 8)
      << "onboarding inplane_smoothing_copies must be in [1, 8], got " << inplane_smoothing_copies;
}

namespace {

// The object point (mm) seen at pixel (u, v) with depth d > 0: the pixel centre unprojected, in object coordinates.
cv::Vec3f ObjectPointAt(int u, int v, float d, const CameraIntrinsics& camera, const Rigid3d& obj_from_cam) {
  const Eigen::Vector3d p = obj_from_cam * camera.Unproject(Eigen::Vector2d(u + 0.5, v + 0.5), d);
  return cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
}

}  // namespace

cv::Mat ObjectCoordinatesFromDepth(const cv::Mat& depth, const CameraIntrinsics& camera, const Rigid3d& cam_from_obj) {
  GP_CHECK(depth.type() == CV_32F) << "depth must be CV_32F (mm)";
  cv::Mat xyz(depth.size(), CV_32FC3, cv::Scalar::all(0));
  const Rigid3d obj_from_cam = cam_from_obj.Inverse();
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    cv::Vec3f* out = xyz.ptr<cv::Vec3f>(v);
    for (int u = 0; u < depth.cols; ++u) {
      if (d[u] > 0) out[u] = ObjectPointAt(u, v, d[u], camera, obj_from_cam);
    }
  }
  return xyz;
}

cv::Mat CroppedObjectCoordinates(const cv::Mat& depth, const cv::Mat& source, const CameraIntrinsics& camera,
                                 const Rigid3d& cam_from_obj) {
  GP_CHECK(depth.type() == CV_32F && depth.isContinuous()) << "depth must be a continuous CV_32F image (mm)";
  GP_CHECK(source.type() == CV_32SC1) << "source must be CV_32S (CropSourceIndex)";
  cv::Mat xyz(source.size(), CV_32FC3, cv::Scalar::all(0));
  const Rigid3d obj_from_cam = cam_from_obj.Inverse();
  const float* d = depth.ptr<float>();
  const int64_t num_pixels = static_cast<int64_t>(depth.rows) * depth.cols;
  for (int y = 0; y < source.rows; ++y) {
    const int32_t* s = source.ptr<int32_t>(y);
    cv::Vec3f* out = xyz.ptr<cv::Vec3f>(y);
    for (int x = 0; x < source.cols; ++x) {
      if (s[x] < 0) continue;
      GP_CHECK(s[x] < num_pixels) << "source index " << s[x] << " outside the depth image";
      if (d[s[x]] <= 0) continue;
      // The same function as ObjectCoordinatesFromDepth, so the same float32 values.
      out[x] = ObjectPointAt(s[x] % depth.cols, s[x] / depth.cols, d[s[x]], camera, obj_from_cam);
    }
  }
  return xyz;
}

namespace {

// Step 2 of OnboardObject for one template view: the crop (tight alpha box, CropResizePad, M_T), its pose, box,
// 224 and 16 x 16 masks, the object coordinates of its patches (and its crop PNG) appended to `bank`; returns the
// crop as the feature backends' input (RGB in [0, 1], black background, mask 0/1, and the object coordinates of
// every crop pixel when `full_xyz`; otherwise only the 16 x 16 patch points the bank keeps are computed).
CropInput AddTemplateCrop(const TemplateView& view, const CameraIntrinsics& camera, bool full_xyz,
                          bool keep_crop_png, TemplateBank* bank) {
  CropInput input;
  const int size = kCropSize;
  // CropTemplate's crop, through the crop's source pixels: the RGBA and the object coordinates are gathered at
  // the 224 x 224 pixels only (equal to cropping the full-image maps, see onboarding_test).
  const CropTransform transform = TemplateCropTransform(view.rgba, size);
  const cv::Mat source = CropSourceIndex(transform, view.rgba.size());
  const cv::Mat crop_rgba = GatherPixels(view.rgba, source);
  bank->poses.push_back(view.cam_from_obj);
  bank->crop_from_image.push_back(transform.crop_from_image);
  bank->boxes.push_back(transform.box);
  cv::Mat channels[4];
  cv::split(crop_rgba, channels);
  const cv::Mat mask = channels[3] > 0;  // 0/255
  cv::Mat mask01 = mask / 255;
  cv::Mat rgb8;
  cv::merge(channels, 3, rgb8);
  cv::Mat rgb;
  rgb8.convertTo(rgb, CV_32FC3, 1.0 / 255.0);
  rgb.setTo(cv::Scalar::all(0), mask == 0);  // the reference relies on the black background; make it explicit
  input.rgb = rgb;
  input.mask = mask01;
  input.cam_from_obj = view.cam_from_obj;
  if (full_xyz) input.xyz = CroppedObjectCoordinates(view.depth, source, camera, view.cam_from_obj);
  bank->masks.insert(bank->masks.end(), mask01.data, mask01.data + size * size);
  const std::vector<uint8_t> patch_mask = PatchMaskFromImageMask(mask01.ptr<uint8_t>(), size, size, 16);
  bank->patch_masks.insert(bank->patch_masks.end(), patch_mask.begin(), patch_mask.end());
  const Rigid3d obj_from_cam = view.cam_from_obj.Inverse();
  for (int row = 0; row < 16; ++row) {
    for (int col = 0; col < 16; ++col) {
      const int y = 14 * row, x = 14 * col;  // RANSAC's patch -> pixel convention (top-left)
      cv::Vec3f p(NAN, NAN, NAN);
      if (mask01.at<uint8_t>(y, x) != 0) {
        if (full_xyz) {
          p = input.xyz.at<cv::Vec3f>(y, x);
        } else {  // CroppedObjectCoordinates at this one pixel (the same float32 values)
          const int32_t s = source.at<int32_t>(y, x);
          const float d = s >= 0 ? view.depth.ptr<float>()[s] : 0.0f;
          p = d > 0 ? ObjectPointAt(s % view.depth.cols, s / view.depth.cols, d, camera, obj_from_cam)
                    : cv::Vec3f(0, 0, 0);
        }
      }
      for (int k = 0; k < 3; ++k) bank->patch_xyz.push_back(p[k]);
    }
  }
  if (keep_crop_png) {
    cv::Mat bgr;
    cv::cvtColor(rgb8, bgr, cv::COLOR_RGB2BGR);
    std::vector<uint8_t> png;
    cv::imencode(".png", bgr, png);
    bank->crop_png.push_back(std::move(png));
  }
  return input;
}

// Runs `produce` on a second thread, which hands batches to its `deliver` argument, and `consume` on this thread
// for each batch in order, with at most two batches waiting. An exception on either side stops both (the producer
// at its next delivery) and is rethrown here after the producer thread has ended.
void BatchPipeline(const std::function<void(const std::function<void(std::vector<CropInput>&&)>&)>& produce,
                   const std::function<void(const std::vector<CropInput>&)>& consume) {
  struct Stopped {};  // thrown inside the producer when the consumer has given up
  std::mutex mutex;
  std::condition_variable changed;
  std::deque<std::vector<CropInput>> queue;
  bool produced_all = false, stop = false;
  std::exception_ptr producer_error;
  std::thread producer([&]() {
    try {
      produce([&](std::vector<CropInput>&& batch) {
        std::unique_lock<std::mutex> lock(mutex);
        changed.wait(lock, [&]() { return stop || queue.size() < 2; });
        if (stop) throw Stopped{};
        queue.push_back(std::move(batch));
        changed.notify_all();
      });
    } catch (const Stopped&) {
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex);
      producer_error = std::current_exception();
    }
    std::lock_guard<std::mutex> lock(mutex);
    produced_all = true;
    changed.notify_all();
  });
  auto finish = [&]() {
    {
      std::lock_guard<std::mutex> lock(mutex);
      stop = true;
      changed.notify_all();
    }
    producer.join();
  };
  try {
    while (true) {
      std::vector<CropInput> batch;
      {
        std::unique_lock<std::mutex> lock(mutex);
        changed.wait(lock, [&]() { return !queue.empty() || produced_all; });
        if (producer_error || queue.empty()) break;  // failed, or every batch consumed
        batch = std::move(queue.front());
        queue.pop_front();
        changed.notify_all();
      }
      consume(batch);
    }
  } catch (...) {
    finish();
    throw;
  }
  finish();
  if (producer_error) std::rethrow_exception(producer_error);
}

}  // namespace

std::vector<float> InplaneSmoothedAeFeatures(FeatureBackend& backend, const std::vector<CropInput>& batch,
                                             double degrees, int copies_per_side) {
  std::vector<float> features = backend.AeFeatures(batch);
  std::vector<CropInput> copies;
  std::vector<Eigen::Matrix3d> crop_from_copy;
  for (const CropInput& crop : batch) {
    const cv::Mat rgba = MaskedRgba(crop.rgb, crop.mask);
    for (int k = 1; k <= copies_per_side; ++k) {
      for (const double sign : {-1.0, 1.0}) {
        const double angle = sign * k * degrees / copies_per_side * M_PI / 180.0;
        Eigen::Matrix3d copy_from_crop;
        copies.push_back(InplaneRotatedCrop(rgba, crop.mask, TightBox(crop.mask), angle, kCropSize, &copy_from_crop));
        crop_from_copy.push_back(copy_from_crop.inverse());
      }
    }
  }
  const std::vector<float> copy_features = backend.AeFeatures(copies);
  const int d = backend.AeDim();
  for (size_t j = 0; j < copies.size(); ++j) {
    float* out = features.data() + (j / (2 * copies_per_side)) * d * kPatchCount;
    const float* in = copy_features.data() + j * d * kPatchCount;
    for (const PatchMatch& m : RotatedCopyMatches(copies[j].mask, crop_from_copy[j])) {
      for (int k = 0; k < d; ++k) out[k * kPatchCount + m.templ.index()] += in[k * kPatchCount + m.query.index()];
    }
  }
  for (size_t i = 0; i < batch.size(); ++i) {
    float* f = features.data() + i * d * kPatchCount;
    for (int cell = 0; cell < kPatchCount; ++cell) {
      double norm = 0;
      for (int k = 0; k < d; ++k) norm += static_cast<double>(f[k * kPatchCount + cell]) * f[k * kPatchCount + cell];
      const float scale = norm > 0 ? static_cast<float>(1.0 / std::sqrt(norm)) : 0.0f;
      for (int k = 0; k < d; ++k) f[k * kPatchCount + cell] *= scale;
    }
  }
  return features;
}

TemplateBank OnboardObject(const TriangleMesh& mesh, const std::string& mesh_path, FeatureBackend& backend,
                           const OnboardingOptions& options, OnboardingReport* report) {
  options.Check();
  mesh.Check();
  GP_CHECK(options.inplane_smoothing_deg == 0 || !backend.NeedsObjectCoordinates())
      << "onboarding inplane_smoothing_deg needs network features; the backend '" << backend.Description()
      << "' reads object coordinates";
  Timer total;
  OnboardingReport local_report;
  TemplateBank bank;
  bank.mesh_path = mesh_path;
  bank.mesh_hash = FileExists(mesh_path) ? HashFile(mesh_path) : "in-memory";
  bank.object_name = mesh_path.empty() ? "object" : mesh_path.substr(mesh_path.find_last_of('/') + 1);
  bank.features_id = backend.Id();
  bank.features_description = backend.Description();
  bank.diameter_mm = MeshDiameter(mesh.vertices);
  bank.level = options.render.level;
  bank.template_distance_mm = options.render.distance_mm;
  bank.inplane_smoothing_deg = options.inplane_smoothing_deg;
  bank.inplane_smoothing_copies = options.inplane_smoothing_copies;
  bank.template_camera = options.render.camera;
  bank.ae_dim = backend.AeDim();
  bank.ist_dim = backend.IstDim();

  // 1. Render, 2. crop (tight alpha box, CropResizePad, M_T; masks, object coordinates) and 3. features, one
  // batch at a time: each view is cropped as soon as it is rendered, and every `batch_size` crops go through F_ae
  // and F_ist (the same batches as extracting all crops at once, so the same features) and are then dropped, so
  // that memory stays a few batches of crops (162 float crops held at once cost ~200 MB of fresh pages). With
  // overlap_rendering the views are rendered and cropped on a second thread (it owns the EGL context and appends
  // the geometry to the bank) while this thread encodes the previous batch; otherwise in turn on this thread.
  const int num_views = NumTemplateViews(options.render.level);
  const bool full_xyz = backend.NeedsObjectCoordinates();
  const int total_work = 3 * num_views;
  int work_done = 0;
  ProgressBar bar("onboarding templates", num_views, options.show_progress);
  auto report_progress = [&](int done) {
    work_done += done;
    if (options.progress) options.progress(work_done, total_work);
  };
  // Encodes one batch of crops (this thread only: the progress hook may be the Python API's).
  auto encode = [&](const std::vector<CropInput>& batch) {
    report_progress(static_cast<int>(batch.size()));  // rendered
    for (const bool ae : {true, false}) {
      Timer t;
      const std::vector<float> features =
          !ae                                  ? backend.IstFeatures(batch)
          : options.inplane_smoothing_deg > 0 ? InplaneSmoothedAeFeatures(backend, batch, options.inplane_smoothing_deg,
                                                                            options.inplane_smoothing_copies)
                                               : backend.AeFeatures(batch);
      std::vector<float>& out = ae ? bank.ae_features : bank.ist_features;
      out.insert(out.end(), features.begin(), features.end());
      (ae ? local_report.ae_seconds : local_report.ist_seconds) += t.ElapsedSeconds();
      report_progress(static_cast<int>(batch.size()));
    }
    bar.Tick(static_cast<int>(batch.size()));
  };
  // Renders every view and hands each full batch (and the last one) to `deliver`; records the rendering thread's
  // time outside cropping and delivering as render_seconds.
  auto render_batches = [&](const std::function<void(std::vector<CropInput>&&)>& deliver) {
    Timer thread_time;
    double other_seconds = 0;
    std::vector<CropInput> batch;
    RenderTemplateViews(mesh, options.render, [&](int view_index, TemplateView&& view) {
      Timer crop_timer;
      batch.push_back(AddTemplateCrop(view, options.render.camera, full_xyz, options.keep_crop_png, &bank));
      local_report.crop_seconds += crop_timer.ElapsedSeconds();
      if (static_cast<int>(batch.size()) == options.batch_size || view_index + 1 == num_views) {
        Timer deliver_timer;
        deliver(std::move(batch));
        batch.clear();
        other_seconds += deliver_timer.ElapsedSeconds();
      }
    });
    local_report.render_seconds = thread_time.ElapsedSeconds() - local_report.crop_seconds - other_seconds;
  };
  if (options.overlap_rendering) {
    BatchPipeline(render_batches, encode);
  } else {
    render_batches(encode);
  }
  bank.num_templates = static_cast<int>(bank.poses.size());
  GP_CHECK(bank.ae_features.size() == static_cast<size_t>(bank.num_templates) * bank.ae_dim * 256)
      << "onboarding: " << bank.num_templates << " templates rendered but "
      << bank.ae_features.size() / (static_cast<size_t>(bank.ae_dim) * 256) << " encoded";
  bank.Check();
  local_report.total_seconds = total.ElapsedSeconds();
  if (report) *report = local_report;
  return bank;
}

}  // namespace gigapose
