// gigapose train: trains F_ae and F_ist (train/trainer.h) from a JSON options file.

#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/image/image_io.h"
#include "gigapose/train/trainer.h"
#include "gigapose/train/training_plot.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/visualization/line_plot.h"

namespace gigapose {
namespace {

// One 448 x 224 panel per pair: query crop | template crop, every 4th GT correspondence as a line.
void WritePairsPreview(const TrainOptions& options, int count, const std::string& path) {
  PairSampler sampler(MakeMeshSource(options), options.sampler);
  std::vector<cv::Mat> panels;
  for (int i = 0; i < count; ++i) {
    const TrainingPair pair = sampler.Sample(SampleSeed(options.seed, static_cast<uint64_t>(i)));
    cv::Mat panel(224, 448, CV_8UC3);
    pair.query_rgb.copyTo(panel(cv::Rect(0, 0, 224, 224)));
    pair.template_rgb.copyTo(panel(cv::Rect(224, 0, 224, 224)));
    const PatchCorrespondences& c = pair.correspondences;
    for (const PatchMatch& m : c.matches) {
      const int k = m.query.index();
      if (k % 4 != 0) continue;  // every 4th patch, for legibility
      const cv::Point q(static_cast<int>(m.query.Centre().x()), static_cast<int>(m.query.Centre().y()));
      const cv::Point t(kCropSize + static_cast<int>(m.templ.Centre().x()), static_cast<int>(m.templ.Centre().y()));
      const cv::Scalar color(60 + (k * 37) % 196, 255 - (k * 53) % 196, (k * 97) % 255);
      cv::line(panel, q, t, color, 1, cv::LINE_AA);
    }
    char text[96];
    std::snprintf(text, sizeof(text), "#%d  s %.2f  inplane %.0f deg  %d pairs  occl %d", i, pair.relative_scale,
                  pair.inplane_angle * 180.0 / M_PI, c.num_valid(), pair.num_occluders);
    cv::putText(panel, text, {4, 216}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(255, 255, 0), 1, cv::LINE_AA);
    panels.push_back(panel);
  }
  WriteImageRgb(path, StackPanels(panels, 3));
}

// --export-weights: the weights of the latest checkpoint of the run in `out` (its options from `config`, default
// <out>/options.json) written to `export_path` with the given recommendations.
void ExportWeights(const std::string& config, const std::string& out, const std::string& export_path,
                   const std::string& inference_dtype, int query_rotations) {
  GP_CHECK(!out.empty()) << "--export-weights needs --out RUN_DIR";
  TrainOptions run_options = ReadTrainOptions(config.empty() ? JoinPaths(out, "options.json") : config);
  Trainer trainer(run_options, out, /*resume=*/true);
  GP_CHECK(inference_dtype.empty() || inference_dtype == "bf16" || inference_dtype == "fp32")
      << "--inference-dtype must be bf16 or fp32, got '" << inference_dtype << "'";
  GP_CHECK(query_rotations >= 0 && query_rotations <= 64) << "--query-rotations must be in [0, 64]";
  WeightRecommendations recommendations;
  recommendations.inference_dtype = inference_dtype;
  recommendations.query_rotations = query_rotations;
  trainer.SaveWeights(export_path, recommendations);
  std::printf("%s (step %lld)\n", export_path.c_str(), static_cast<long long>(trainer.step()));
}

}  // namespace

int RunTrain(int argc, char** argv) {
  CLI::App app{
      "Train GigaPose's networks (F_ae: DINOv2 ViT with InfoNCE on GT patch correspondences; F_ist: ResNet + "
      "scale/in-plane regressor) on rendered query/template pairs of the Sweet Home 3D furniture corpus. Writes "
      "<out>/options.json, log.csv, val.csv and plot.png (losses and validation metrics), checkpoints/ (every checkpoint_every steps and on SIGINT/SIGTERM) and, at the "
      "end, weights.gpw (a weight file for the other commands)."};
  std::string config, out;
  bool resume = false, print_defaults = false, corpus_only = false, plot_only = false;
  int64_t steps = -1;
  app.add_option("--config", config,
                 "training options JSON (configs/train*.json); unknown keys and impossible values are rejected "
                 "before any work. With --resume it defaults to <out>/options.json");
  app.add_option("--out", out, "run directory (created; must not hold a run unless --resume)");
  app.add_flag("--resume", resume, "continue the run in --out exactly (model, optimiser, step, RNG, data position)");
  app.add_option("--steps", steps, "override the options' total number of steps (e.g. to extend a resumed run)");
  app.add_flag("--print-default-config", print_defaults, "print the default options as JSON to stdout and exit");
  app.add_flag("--build-corpus-only", corpus_only,
               "only build (or check) the cached mesh corpus of the options' 'corpus' section and print its report");
  int preview_pairs = 0;
  app.add_option("--preview-pairs", preview_pairs,
                 "write <out>/pairs_preview.png: the first N training pairs of the options' data stream (query crop | "
                 "template crop, GT patch correspondences as lines, GT scale and in-plane angle) and exit");
  int64_t generate_pairs = 0;
  app.add_option("--generate-pairs", generate_pairs,
                 "render the first N pairs of the config's data stream into its pair cache (queue.cache_dir) and "
                 "exit: candidates trained on the same stream then read them");
  std::string export_path;
  app.add_option("--export-weights", export_path,
                 "write the weights of the run's latest checkpoint (in --out) to this weight file and exit "
                 "(for evaluating a run that is still going or was stopped)");
  std::string inference_dtype;
  app.add_option("--inference-dtype", inference_dtype,
                 "with --export-weights: record the measured inference precision recommendation (bf16 or fp32) in "
                 "the weight file; the commands then run it so unless --force-fp32");
  int query_rotations = 0;
  app.add_option("--query-rotations", query_rotations,
                 "with --export-weights: record the in-plane rotated query crops the model was measured with "
                 "(PoseEstimatorOptions::query_rotations; the commands then use them unless told otherwise)");
  app.add_flag("--plot-only", plot_only,
               "only (re)draw <out>/plot.png from <out>/log.csv and val.csv (losses, validation accuracy, errors)");
  CLI11_PARSE(app, argc, argv);

  if (plot_only) {
    GP_CHECK(!out.empty()) << "--plot-only needs --out RUN_DIR";
    WriteTrainingPlot(out);
    std::printf("%s\n", JoinPaths(out, "plot.png").c_str());
    return 0;
  }

  if (print_defaults) {
    std::printf("%s\n", ToJson(TrainOptions()).dump(2).c_str());
    return 0;
  }
  if (generate_pairs > 0) {
    GP_CHECK(!config.empty()) << "--generate-pairs needs --config";
    const int64_t rendered = FillPairCache(ReadTrainOptions(config), generate_pairs);
    std::printf("{\"pairs\": %lld, \"rendered\": %lld}\n", static_cast<long long>(generate_pairs),
                static_cast<long long>(rendered));
    return 0;
  }
  if (preview_pairs > 0) {
    GP_CHECK(!out.empty()) << "--preview-pairs needs --out DIR";
    GP_CHECK(!config.empty()) << "--preview-pairs needs --config";
    const TrainOptions preview_options = ReadTrainOptions(config);
    CreateDirs(out);
    const std::string path = JoinPaths(out, "pairs_preview.png");
    WritePairsPreview(preview_options, preview_pairs, path);
    std::printf("%s\n", path.c_str());
    return 0;
  }
  if (!export_path.empty()) {
    ExportWeights(config, out, export_path, inference_dtype, query_rotations);
    return 0;
  }
  if (config.empty() && resume && !out.empty()) config = JoinPaths(out, "options.json");
  GP_CHECK(!config.empty()) << "--config is required (see configs/train_tiny.json, or --print-default-config)";
  TrainOptions options = ReadTrainOptions(config);
  if (steps >= 0) options.steps = steps;
  options.Check();
  if (corpus_only) {
    const MeshCorpusReport report = BuildMeshCorpus(options.corpus);
    std::printf("%s\n", report.BriefReport().c_str());
    return 0;
  }
  GP_CHECK(!out.empty()) << "--out is required";
  Trainer trainer(options, out, resume);
  InstallTrainingSignalHandlers();
  const int64_t done = trainer.Run();
  GP_LOG(INFO) << "trained " << done << " steps; now at step " << trainer.step() << " of " << options.steps << " ("
               << out << ")";
  return TrainingStopRequested() ? 130 : 0;
}

}  // namespace gigapose
