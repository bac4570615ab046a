#pragma once

// Validation of a training run on held-out objects (LibTorch header, train layer): the YCB-V models
// (../shared/data/models/ycbv/<name>/textured.obj, metres), never used for training. Per object: its 162
// templates are rendered and cropped as onboarding does (render/template_renderer.h) and described with F_ae;
// queries are rendered as training pairs are (pair_sampler.h, no colour augmentation). Metrics:
//   - top-1 retrieval: the best template of LocalSimilarity (retrieval/local_similarity.h, the reference's
//     test-time matching) vs the query's viewing direction: accuracy at 20 and 40 degrees;
//   - F_ist on the GT nearest template with the GT correspondences: the in-plane angle of the mean
//     normalised (cos, sin) over the pair's patches vs the GT angle (median error, degrees) and the median
//     predicted scale vs the GT scale (median relative error |s / s_gt - 1|).

#include <string>
#include <vector>

#include "gigapose/mesh/triangle_mesh.h"
#include "gigapose/nn/ae_network.h"
#include "gigapose/nn/ist_net.h"
#include "gigapose/train/pair_sampler.h"

namespace gigapose {

struct ValidationOptions {
  // "models_dir": the YCB-V models below (the held-out evaluation objects, issue #6);
  // "corpus_holdout": the corpus meshes the trainer holds out (TrainOptions::corpus_holdout), for choosing
  // settings without looking at the reported YCB-V / T-LESS sets.
  std::string source = "models_dir";
  std::string models_dir;      // YCB-V models (<dir>/<name>/textured.obj in metres); empty = no validation
  int max_objects = 5;         // first N objects (sorted by name)
  int queries_per_object = 4;  // rendered queries per object
  int every = 0;               // run every N training steps (0 = only at the end of Run)
  uint64_t seed = 12345;       // query seeds (fixed: the same queries at every validation)
  int max_texture_size = 1024; // downscale the 4096^2 YCB textures
  void Check() const;
  bool enabled() const { return source == "corpus_holdout" || !models_dir.empty(); }
};

struct ValidationReport {
  int num_queries = 0;
  double accuracy_20deg = 0, accuracy_40deg = 0;  // fraction of queries
  double median_viewpoint_error_deg = 0;          // top-1 template vs query viewing direction
  double median_inplane_error_deg = 0;
  double median_scale_error = 0;                  // |s / s_gt - 1|
  double seconds = 0;
  std::string BriefReport() const;
};

// Loads the validation meshes (mm) named by options (throws naming the directory if none loads).
std::vector<TriangleMesh> LoadValidationMeshes(const ValidationOptions& options);

// Runs the networks in eval mode (restores their training flags after).
ValidationReport Validate(AeNetworkImpl& ae, IstNet& ist, const std::vector<TriangleMesh>& meshes,
                          const PairSamplerOptions& sampler_options, const ValidationOptions& options);

}  // namespace gigapose
