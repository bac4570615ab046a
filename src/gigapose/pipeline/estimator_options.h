#pragma once

// The tunables of an estimate as named options (util/option_registry.h): the same names in JSON configs and on
// the command line (`gigapose estimate --similarity.k 5 --ransac.pixel_threshold 14 --refine.iterations 3`).
//
//   similarity.*  LocalSimilarityOptions (k, sim_threshold, patch_threshold)
//   ransac.*      RansacOptions (pixel_threshold, method one|kabsch|pnp, refine_translation, ...)
//   recovery.*    PoseRecoveryOptions (correct_off_axis)
//   query_rotations, canonical_inplane, coarse_improvements, min_correspondences, onboarding.level, onboarding.batch_size, network.batch_size,
//   network.threads, network.inter_op
//   refine.*      RefinementOptions (iterations, hypotheses, subdivisions, ...)
// Defaults are the reference's (see each struct). PoseEstimatorOptions::Check is defined here too.

#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/pose_refiner.h"
#include "gigapose/util/option_registry.h"

namespace gigapose {

void RegisterOptions(PoseEstimatorOptions* options, OptionRegistry* registry);
void RegisterOptions(RefinementOptions* options, OptionRegistry* registry, const std::string& prefix = "refine.");

// "one" / "kabsch" (the option "ransac.method" also takes "pnp": CoarsePoseOptions::method = kPnp).
std::string CorrespondenceMethodName(CorrespondenceMethod method);
CorrespondenceMethod ParseCorrespondenceMethod(const std::string& name);  // throws naming the value

}  // namespace gigapose
