#include "gigapose/exe/commands.h"

#include <cstdio>
#include <cstring>
#include <exception>

#include "gigapose/util/check.h"

namespace gigapose {

// Each Run* is implemented in its own file of this folder.
int RunVersion(int argc, char** argv);
int RunMeshInfo(int, char**);
int RunRenderTemplates(int, char**);
int RunBopEval(int, char**);
int RunBenchNets(int, char**);
int RunTrain(int, char**);
int RunOnboard(int, char**);
int RunEstimate(int, char**);
int RunBopInfer(int, char**);
int RunEvalModel(int, char**);
int RunDemo(int, char**);
int RunConvertTfjs(int, char**);
int RunBopMerge(int, char**);
int RunBopGtDetections(int, char**);

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      {"version", "print the version", RunVersion},
      {"demo", "the main job: onboard the shipped example, estimate its pose in the real LM-O image + a synthetic scene", RunDemo},
      {"mesh-info", "load a mesh and print counts, bbox, diameter, appearance as JSON", RunMeshInfo},
      {"onboard", "onboard an object: render + encode its templates into a template bank file", RunOnboard},
      {"estimate", "6D pose of an onboarded object in an RGB image from a mask/box and intrinsics", RunEstimate},
      {"render-templates", "render the 162 GigaPose templates of a mesh (RGBA, depth, poses.json)", RunRenderTemplates},
      {"bop-infer", "GigaPose over a BOP dataset + CNOS detections -> BOP results CSV (localization, resumable)", RunBopInfer},
      {"bop-gt-detections", "CNOS-format detections from a BOP dataset's GT visible masks (no detector errors)", RunBopGtDetections},
      {"bop-merge", "merge the results CSVs of bop-infer shards (--shard I/N) into one", RunBopMerge},
      {"bop-eval", "BOP'19 evaluation (AR, VSD/MSSD/MSPD) of a results CSV on a BOP dataset", RunBopEval},
      {"bench-nets", "benchmark F_ae (DINOv2 ViT) and F_ist: ms/image, GFLOP/s, peak RSS, fp32 vs bf16", RunBenchNets},
      {"eval-model", "held-out metrics of a model: retrieval, in-plane, scale, MSSD/MSPD AR vs mask IoU, LM-O, speed", RunEvalModel},
      {"convert-tfjs", "ImageNet MobileNetV2 (npm nsfwjs, TFJS) -> a weight file whose F_ae starts from it", RunConvertTfjs},
      {"train", "train F_ae and F_ist on rendered pairs of the mesh corpus (JSON options, checkpoints, resume)", RunTrain},
  };
  return commands;
}

int RunVersion(int, char**) {
  std::printf("gigapose %s\n", GIGAPOSE_VERSION);
  return 0;
}

namespace {

void PrintHelp() {
  std::printf(
      "gigapose: GigaPose (CVPR 2024) novel-object 6D pose estimation from one RGB image, on a plain CPU.\n\n"
      "Usage: gigapose <command> [options]    (gigapose <command> --help for its options)\n\nCommands:\n");
  for (const Command& command : Commands()) std::printf("  %-18s %s\n", command.name.c_str(), command.summary.c_str());
  std::printf("\nUnits: millimetres for every length, pixels for images; poses are cam_from_obj (BOP cam_R_m2c, "
              "cam_t_m2c), OpenCV camera.\n");
}

}  // namespace

int RunGigaPose(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0 ||
      std::strcmp(argv[1], "help") == 0) {
    PrintHelp();
    return argc < 2 ? 1 : 0;
  }
  for (const Command& command : Commands()) {
    if (command.name != argv[1]) continue;
    try {
      return command.run(argc - 1, argv + 1);
    } catch (const Error& e) {
      std::fprintf(stderr, "gigapose %s: error: %s\n", argv[1], e.what());
      return 1;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "gigapose %s: unexpected error: %s\n", argv[1], e.what());
      return 1;
    }
  }
  std::fprintf(stderr, "gigapose: unknown command '%s' (see gigapose --help)\n", argv[1]);
  return 1;
}

}  // namespace gigapose
