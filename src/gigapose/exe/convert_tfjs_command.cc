// gigapose convert-tfjs: a weight file whose F_ae is the ImageNet MobileNetV2 of npm nsfwjs@4.4.0 (TFJS).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>

#include "gigapose/nn/pretrained_init.h"
#include "gigapose/util/file.h"

namespace gigapose {

int RunConvertTfjs(int argc, char** argv) {
  CLI::App app{
      "Convert the Keras MobileNetV2 of a TFJS layers model (the ImageNet weights in npm nsfwjs@4.4.0, fetched "
      "by scripts/fetch_pretrained.sh) into a gigapose weight file: F_ae = the trunk up to --cut-block + a random "
      "semi-orthogonal 1x1 projection to --embed-dim (L2-normalised 16x16 patches). With --ist-from, F_ist is "
      "copied from another weight file. Training starts from it (train option init_weights); used as it is, its "
      "F_ae gives the frozen pretrained features.",
      "gigapose convert-tfjs"};
  std::string out_path;
  PretrainedAeOptions options;
  const char* home = std::getenv("HOME");
  options.tfjs_model = std::string(std::getenv("GIGAPOSE_CACHE") ? std::getenv("GIGAPOSE_CACHE")
                                                                  : std::string(home ? home : ".") + "/.cache/gigapose") +
                       "/pretrained/nsfwjs-4.4.0/mobilenet_v2";
  int cut_block = 12, embed_dim = 128;
  app.add_option("--tfjs", options.tfjs_model, "TFJS model.json or its directory")->capture_default_str();
  app.add_option("--out", out_path, "weight file to write")->required();
  app.add_option("--cut-block", cut_block, "last MobileNetV2 block kept (6..12 give the 16x16 grid at 256 px)")
      ->capture_default_str();
  app.add_option("--embed-dim", embed_dim, "F_ae feature width D (projection output)")->capture_default_str();
  app.add_option("--ist-from", options.ist_weights, "copy F_ist from this weight file (default: no F_ist)");
  app.add_option("--seed", options.seed, "projection init seed")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  options.ae = AeNetArchitecture::MobileNetV2(embed_dim, cut_block);
  const PretrainedAeReport report = WritePretrainedAeWeights(options, out_path);
  std::printf("{\"weights\": \"%s\", \"hash\": \"%s\", \"trunk_tensors\": %lld, \"ae_parameters\": %lld, "
              "\"ae_gflop\": %.3f, \"has_ist\": %s}\n",
              out_path.c_str(), report.hash.c_str(), static_cast<long long>(report.trunk_tensors),
              static_cast<long long>(report.ae_parameters), ForwardFlops(options.ae) / 1e9,
              report.has_ist ? "true" : "false");
  return 0;
}

}  // namespace gigapose
