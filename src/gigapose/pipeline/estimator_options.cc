#include "gigapose/pipeline/estimator_options.h"

#include "gigapose/util/check.h"

namespace gigapose {

std::string CorrespondenceMethodName(CorrespondenceMethod method) {
  switch (method) {
    case CorrespondenceMethod::kOneCorrespondence: return "one";
    case CorrespondenceMethod::kTwoCorrespondenceKabsch: return "kabsch";
  }
  return "?";
}

CorrespondenceMethod ParseCorrespondenceMethod(const std::string& name) {
  if (name == "one") return CorrespondenceMethod::kOneCorrespondence;
  if (name == "kabsch") return CorrespondenceMethod::kTwoCorrespondenceKabsch;
  GP_THROW() << "unknown correspondence method '" << name << "' (one, kabsch, pnp)";
}

void PoseEstimatorOptions::Check() const {
  network.Check();
  onboarding.Check();
  similarity.Check();
  coarse.Check();
  GP_CHECK(min_correspondences >= 1) << "min_correspondences must be >= 1, got " << min_correspondences;
  GP_CHECK(query_rotations >= 0 && query_rotations <= 64)
      << "query_rotations must be in [0, 64] (0 = the weight file's recommendation), got " << query_rotations;
  GP_CHECK(canonical_inplane >= -1 && canonical_inplane <= similarity.k)
      << "canonical_inplane must be -1 (the weight file's), 0 (off) or a number of canonical crops up to the top-K ("
      << similarity.k << "), got " << canonical_inplane;
  GP_CHECK(coarse_improvements >= -1 && coarse_improvements <= 1)
      << "coarse_improvements must be -1 (the weight file's), 0 (off) or 1 (on), got " << coarse_improvements;
  GP_CHECK(angle_search == -1 || angle_search == 0 || (angle_search >= 2 && angle_search <= 64))
      << "angle_search must be -1 (the weight file's), 0 (off) or a number of angles in [2, 64], got "
      << angle_search;
  GP_CHECK(canonical_reuse_deg >= 0 && canonical_reuse_deg <= 180)
      << "canonical_reuse_deg must be in [0, 180] degrees, got " << canonical_reuse_deg;
  GP_CHECK(angle_search_crops >= 1 && angle_search_crops <= 8)
      << "angle_search_crops must be in [1, 8], got " << angle_search_crops;
  GP_CHECK(angle_search_grid >= 4 && angle_search_grid <= 16)
      << "angle_search_grid must be in [4, 16], got " << angle_search_grid;
  GP_CHECK(angle_search_scoring == "patch" || angle_search_scoring == "cell")
      << "angle_search_scoring must be 'patch' or 'cell', got '" << angle_search_scoring << "'";
  GP_CHECK(similarity_bf16 >= -1 && similarity_bf16 <= 1)
      << "similarity_bf16 must be -1 (as the networks), 0 (fp32) or 1 (bf16), got " << similarity_bf16;
  GP_CHECK(angle_search_views >= 0)
      << "angle_search_views must be >= 0 (0 = every template), got " << angle_search_views;
  GP_CHECK(query_rotations <= 1 || coarse.method != CoarsePoseMethod::kPnp)
      << "query_rotations > 1 is not supported with the PnP correspondence method";
}

void RegisterOptions(PoseEstimatorOptions* o, OptionRegistry* r) {
  r->Add("similarity.k", &o->similarity.k, "templates kept by the retrieval (top-K)");
  r->Add("similarity.sim_threshold", &o->similarity.sim_threshold, "patch similarities below are set to 0");
  r->Add("similarity.patch_threshold", &o->similarity.patch_threshold, "cycle-consistency radius (patches)");
  r->Add("ransac.pixel_threshold", &o->coarse.ransac.pixel_threshold, "RANSAC inlier radius (query-crop pixels)");
  CoarsePoseOptions* coarse = &o->coarse;
  r->AddText("ransac.method",
             [coarse] {
               return coarse->method == CoarsePoseMethod::kPnp ? std::string("pnp")
                                                               : CorrespondenceMethodName(coarse->ransac.method);
             },
             [coarse](const std::string& s) {
               // "pnp" selects the PnP coarse method (CoarsePoseOptions::method); the others are RANSAC's.
               coarse->method = s == "pnp" ? CoarsePoseMethod::kPnp : CoarsePoseMethod::kSimilarity2d;
               if (s != "pnp") coarse->ransac.method = ParseCorrespondenceMethod(s);
             },
             "one (the reference: one correspondence + predicted scale / rotation), kabsch (two-correspondence "
             "2D similarity), pnp (EPnP from the template depth)");
  r->Add("ransac.refine_translation", &o->coarse.ransac.refine_translation,
         "least-squares translation over the winner's inliers (not in the reference)");
  r->Add("ransac.max_pair_hypotheses", &o->coarse.ransac.max_pair_hypotheses, "kabsch: pair hypotheses at most");
  r->Add("recovery.correct_off_axis", &o->coarse.recovery.correct_off_axis,
         "rotate the recovered pose by the ray to the object (not in the reference)");
  r->Add("query_rotations", &o->query_rotations,
         "in-plane rotated query crops (1 = the reference, 0 = the weight file's recommendation)");
  r->Add("canonical_inplane", &o->canonical_inplane,
         "a second pass on the query cropped rotated back by the first N distinct in-plane angles of the "
         "hypotheses, best first (not in the reference): N = 1..5 canonical crops, 0 = off, -1 = the weight file's "
         "recommendation");
  r->Add("coarse_improvements", &o->coarse_improvements,
         "ransac.refine_translation + recovery.correct_off_axis together (not in the reference): 1 = on, 0 = off, "
         "-1 = the weight file's recommendation");
  r->Add("angle_search", &o->angle_search,
         "a coarse in-plane angle search among the templates rotated by N angles, at a reduced resolution, that "
         "replaces query_rotations' ring (not in the reference; 0 = off, -1 = the weight file's recommendation)");
  r->Add("canonical_reuse_deg", &o->canonical_reuse_deg,
         "with canonical_inplane: a canonical angle within this many degrees of its hypothesis's own crop adds no "
         "crop (0 = always a crop)");
  r->Add("angle_search_crops", &o->angle_search_crops, "with angle_search: the best angles cropped at full resolution");
  r->Add("angle_search_grid", &o->angle_search_grid,
         "with angle_search: F_ae cells per side of the search (16 = full resolution)");
  r->Add("angle_search_views", &o->angle_search_views,
         "with angle_search: the templates rotated for the search, farthest apart in viewing direction (0 = all)");
  r->Add("angle_search_keep_crop0", &o->angle_search_keep_crop0,
         "with angle_search: crop 0 (the detection's crop as it is) is searched beside the search's crop (false: only "
         "when the search chose angle 0; faster, a flat in-plane curve, worse on upright queries)");
  r->Add("angle_search_scoring", &o->angle_search_scoring,
         "with angle_search: 'patch' (the retrieval's similarity: each query patch's best match anywhere on the "
         "template) or 'cell' (each cell against the same cell of the rotated template; faster)");
  r->Add("similarity_bf16", &o->similarity_bf16,
         "patch similarities of the retrieval and the angle search in bfloat16 (not in the reference; faster, "
         "slightly less accurate): 0 = fp32, 1 = bf16, -1 = as the networks run");
  r->Add("min_correspondences", &o->min_correspondences, "fewer correspondences for the best candidate = failure");
  r->Add("onboarding.level", &o->onboarding.render.level, "template icosphere level (1 = 162 views, the reference)");
  r->Add("onboarding.batch_size", &o->onboarding.batch_size, "template crops per network call");
  r->Add("onboarding.inplane_smoothing_deg", &o->onboarding.inplane_smoothing_deg,
         "average each template's F_ae features with copies rotated in-plane by -+ this angle (degrees; not in the "
         "reference; 0 = off)");
  r->Add("onboarding.inplane_smoothing_copies", &o->onboarding.inplane_smoothing_copies,
         "with onboarding.inplane_smoothing_deg: rotated copies per side, at k / n x the angle");
  r->Add("network.batch_size", &o->network.batch_size, "images per forward pass");
  r->Add("network.threads", &o->network.num_threads, "torch threads (0 = all cores)");
  r->Add("network.inter_op", &o->network.inter_op,
         "small forwards side by side on single-threaded workers, one per thread (the same results; false: every "
         "forward over all threads, for a machine busy with other work)");
}

void RegisterOptions(RefinementOptions* o, OptionRegistry* r, const std::string& p) {
  r->Add(p + "iterations", &o->iterations, "render-and-match refinement iterations (0 = off, the reference)");
  r->Add(p + "subdivisions", &o->subdivisions, "sub-patch offsets per axis of the rendered crops");
  r->Add(p + "crops_per_pass", &o->crops_per_pass, "rendered crops per F_ae call (speed only; the same pose)");
  r->Add(p + "search_radius", &o->search_radius, "patches around a query patch searched in the render");
  r->Add(p + "min_similarity", &o->min_similarity, "cosine similarity a match needs");
  r->Add(p + "temperature", &o->temperature, "soft arg-max temperature over the candidates");
  r->Add(p + "inlier_threshold_px", &o->inlier_threshold_px, "PnP inlier reprojection error (image pixels)");
  r->Add(p + "min_inliers", &o->min_inliers, "fewer inliers reject the iteration");
  r->Add(p + "converged_mm", &o->converged_mm, "stop when the pose moves less than this (mm)");
  r->Add(p + "verification.mask_weight", &o->verification.mask_weight, "weight of the silhouette IoU");
  r->Add(p + "verification.feature_weight", &o->verification.feature_weight, "weight of the F_ae agreement");
  r->Add(p + "verification.inlier_weight", &o->verification.inlier_weight, "weight of the inlier ratio");
  r->Add(p + "verification.depth_weight", &o->verification.depth_weight, "weight of the depth agreement (RGB-D)");
  r->Add(p + "depth.icp_iterations", &o->depth.icp_iterations, "RGB-D: projective ICP rounds after the refinement");
  r->Add(p + "depth.icp_max_distance", &o->depth.icp_max_distance, "RGB-D: ICP pair distance limit (x diameter)");
  r->Add(p + "depth.tolerance", &o->depth.tolerance, "RGB-D: depth agreement tolerance (x diameter)");
}

}  // namespace gigapose
