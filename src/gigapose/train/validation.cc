#include "gigapose/train/validation.h"

#include "gigapose/train/trainer.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "gigapose/geometry/template_poses.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/render/template_renderer.h"
#include "gigapose/retrieval/local_similarity.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/statistics.h"
#include "gigapose/util/timer.h"

namespace gigapose {
namespace fs = std::filesystem;

void ValidationOptions::Check() const {
  GP_CHECK(max_objects >= 1) << "ValidationOptions.max_objects must be >= 1, got " << max_objects;
  GP_CHECK(queries_per_object >= 1) << "ValidationOptions.queries_per_object must be >= 1, got " << queries_per_object;
  GP_CHECK(every >= 0) << "ValidationOptions.every must be >= 0, got " << every;
  GP_CHECK(max_texture_size >= 16) << "ValidationOptions.max_texture_size must be >= 16";
  GP_CHECK(source == "models_dir" || source == "corpus_holdout")
      << "ValidationOptions.source must be \"models_dir\" or \"corpus_holdout\", got \"" << source << "\"";
}

std::string ValidationReport::BriefReport() const {
  std::ostringstream s;
  s << num_queries << " validation queries: top-1 acc@20deg " << accuracy_20deg << ", acc@40deg " << accuracy_40deg
    << ", median viewpoint error " << median_viewpoint_error_deg << " deg, median in-plane error "
    << median_inplane_error_deg << " deg, median scale error " << median_scale_error << " (" << seconds << " s)";
  return s.str();
}

namespace {

// CLIP-normalised N x 3 x 224 x 224 from 224x224 RGB uint8 crops.
torch::Tensor ToTensor(const std::vector<cv::Mat>& crops) {
  static const float kMean[3] = {0.48145466f, 0.4578275f, 0.40821073f};
  static const float kStd[3] = {0.26862954f, 0.26130258f, 0.27577711f};
  torch::Tensor out = torch::empty({static_cast<int64_t>(crops.size()), 3, 224, 224}, torch::kFloat32);
  float* data = out.data_ptr<float>();
  for (size_t i = 0; i < crops.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      float* plane = data + (i * 3 + c) * 224 * 224;
      for (int y = 0; y < 224; ++y) {
        const cv::Vec3b* row = crops[i].ptr<cv::Vec3b>(y);
        for (int x = 0; x < 224; ++x) plane[y * 224 + x] = (row[x][c] / 255.0f - kMean[c]) / kStd[c];
      }
    }
  }
  return out;
}

}  // namespace

std::vector<TriangleMesh> LoadValidationMeshes(const ValidationOptions& options) {
  options.Check();
  GP_CHECK(DirExists(options.models_dir)) << "validation models directory '" << options.models_dir
                                          << "' does not exist";
  std::vector<std::string> names;
  for (const auto& item : fs::directory_iterator(options.models_dir)) {
    if (FileExists(JoinPaths(item.path().string(), "textured.obj"))) names.push_back(item.path().string());
  }
  std::sort(names.begin(), names.end());
  std::vector<TriangleMesh> meshes;
  for (const std::string& dir : names) {
    if (static_cast<int>(meshes.size()) >= options.max_objects) break;
    MeshLoadOptions load;
    load.units = MeshUnits::kMetres;  // YCB google_16k OBJ files are in metres
    try {
      TriangleMesh mesh = LoadMesh(JoinPaths(dir, "textured.obj"), load);
      NormalizeMesh(&mesh, (mesh.MaxCorner() - mesh.MinCorner()).norm());  // re-centre on the bbox, keep size
      for (MeshMaterial& m : mesh.materials) {
        const int longer = std::max(m.texture.cols, m.texture.rows);
        if (!m.texture.empty() && longer > options.max_texture_size) {
          const double f = static_cast<double>(options.max_texture_size) / longer;
          cv::resize(m.texture, m.texture, cv::Size(), f, f, cv::INTER_AREA);
        }
      }
      meshes.push_back(std::move(mesh));
    } catch (const Error& e) {
      GP_LOG(WARNING) << "validation: skipping '" << dir << "': " << e.what();
    }
  }
  GP_CHECK(!meshes.empty()) << "no validation model could be loaded from '" << options.models_dir << "'";
  return meshes;
}

ValidationReport Validate(AeNetworkImpl& ae, IstNet& ist, const std::vector<TriangleMesh>& meshes,
                          const PairSamplerOptions& sampler_options, const ValidationOptions& options) {
  options.Check();
  Timer timer;
  const bool ae_training = ae.is_training(), ist_training = ist->is_training();
  ae.eval();
  ist->eval();
  torch::NoGradGuard no_grad;
  PairSamplerOptions sampler = sampler_options;
  sampler.color_augmentation = false;
  sampler.max_occluders = 0;
  std::vector<double> view_errors, inplane_errors, scale_errors;
  int ok20 = 0, ok40 = 0;
  const std::vector<Rigid3d> template_poses = TemplatePoses(sampler.template_level, sampler.template_distance_mm);
  for (size_t object = 0; object < meshes.size(); ++object) {
    // Templates as onboarding renders and crops them.
    TemplateRenderOptions render;
    render.level = sampler.template_level;
    render.distance_mm = sampler.template_distance_mm;
    const TemplateSet set = RenderTemplates(meshes[object], render);
    std::vector<cv::Mat> crops;
    std::vector<uint8_t> template_masks;
    for (const TemplateView& view : set.views) {
      const TemplateCrop crop = CropTemplate(view.rgba);
      cv::Mat rgb, alpha;
      cv::cvtColor(crop.rgba, rgb, cv::COLOR_RGBA2RGB);
      cv::extractChannel(crop.rgba, alpha, 3);
      cv::Mat masked = cv::Mat::zeros(rgb.size(), CV_8UC3);
      rgb.copyTo(masked, alpha);
      crops.push_back(masked);
      const std::vector<uint8_t> m = PatchMaskFromImageMask(alpha, 16);
      template_masks.insert(template_masks.end(), m.begin(), m.end());
    }
    std::vector<torch::Tensor> parts;
    for (size_t start = 0; start < crops.size(); start += 32) {
      const std::vector<cv::Mat> chunk(crops.begin() + start, crops.begin() + std::min(crops.size(), start + 32));
      parts.push_back(ae.AeFeatures(ToTensor(chunk)));
    }
    const torch::Tensor template_features = torch::cat(parts).contiguous();
    FeatureMapsView templates_view{template_features.data_ptr<float>(), static_cast<int>(template_features.size(0)),
                                   static_cast<int>(template_features.size(1)), 16};
    const TemplateIndex bank(templates_view, template_masks);

    auto source = std::make_shared<InMemoryMeshSource>(std::vector<TriangleMesh>{meshes[object]});
    PairSampler pairs(source, sampler);
    for (int q = 0; q < options.queries_per_object; ++q) {
      const TrainingPair pair = pairs.Sample(SampleSeed(options.seed, object * 1000 + q));
      const torch::Tensor query_tensor = ToTensor({pair.query_rgb});
      const torch::Tensor query_features = ae.AeFeatures(query_tensor).contiguous();
      FeatureMapsView query_view{query_features.data_ptr<float>(), 1, static_cast<int>(query_features.size(1)), 16};
      const LocalSimilarityReport retrieval = bank.Search(query_view, PatchMaskFromImageMask(pair.query_mask, 16));
      if (!retrieval.candidates.empty()) {
        const int best = retrieval.candidates[0].template_id;
        // Along the rays to the object centres, as eval-model measures it (template_poses.h).
        const double error = ViewingAngleAlongRayDeg(template_poses[best], pair.query.cam_from_obj);
        view_errors.push_back(error);
        ok20 += error <= 20.0;
        ok40 += error <= 40.0;
      } else {
        view_errors.push_back(180.0);
      }
      // F_ist on the GT template with the GT correspondences.
      const torch::Tensor template_tensor = ToTensor({pair.template_rgb});
      const TrainingBatch batch = CollateBatch({pair});
      const IstForwardOutput out = ist->Forward(template_tensor, query_tensor, batch.template_points, batch.query_points);
      if (out.scale.numel() == 0) continue;
      const torch::Tensor mean_cs = out.cos_sin.to(torch::kFloat64).mean(0);
      const double angle = std::atan2(mean_cs[1].item<double>(), mean_cs[0].item<double>());
      double diff = std::fmod(std::abs(angle - pair.inplane_angle), 2 * M_PI);
      if (diff > M_PI) diff = 2 * M_PI - diff;
      inplane_errors.push_back(diff * 180.0 / M_PI);
      const double scale = out.scale.reshape({-1}).to(torch::kFloat64).median().item<double>();
      scale_errors.push_back(std::abs(scale / pair.relative_scale - 1.0));
    }
  }
  ae.train(ae_training);
  ist->train(ist_training);
  ValidationReport report;
  report.num_queries = static_cast<int>(view_errors.size());
  report.accuracy_20deg = report.num_queries ? static_cast<double>(ok20) / report.num_queries : 0;
  report.accuracy_40deg = report.num_queries ? static_cast<double>(ok40) / report.num_queries : 0;
  report.median_viewpoint_error_deg = Median(view_errors);
  report.median_inplane_error_deg = Median(inplane_errors);
  report.median_scale_error = Median(scale_errors);
  report.seconds = timer.ElapsedSeconds();
  return report;
}

}  // namespace gigapose
