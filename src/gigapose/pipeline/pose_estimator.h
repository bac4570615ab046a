#pragma once

// GigaPose coarse pose estimation of a novel object from one RGB image and one detection.
//
// Basic usage:
//
//   PoseEstimatorOptions options;
//   options.weights = "models/gigapose-lite.gpw";              // or a converted official checkpoint
//   std::unique_ptr<PoseEstimator> estimator = PoseEstimator::Create(options);
//
//   TemplateBank bank = estimator->Onboard(LoadMesh("obj_000005.ply"), "obj_000005.ply");  // once per object
//   bank.Save("obj_000005.bank");                                // or TemplateBank::Load(...) later
//
//   Detection detection;
//   detection.mask = mask;                                        // H x W CV_8U, non-zero = object (or set box)
//   CameraIntrinsics camera(fx, fy, cx, cy, width, height);       // OpenCV camera, pixels
//   EstimateReport report = estimator->Estimate(rgb, detection, camera, bank);
//   if (report.success) {
//     const Rigid3d& cam_from_obj = report.hypotheses[0].cam_from_obj;   // R, t (mm)
//   }
//
// The steps (paper Fig. 2; docs/REFERENCE.md §3, §6–§8): mask the RGB, crop the detection box,
// letterbox to 224 (M_Q), F_ae features, patch-level nearest-neighbour template retrieval (top-5), F_ist
// features + heads per correspondence (scale, in-plane), one-correspondence RANSAC per candidate, candidates
// re-ranked by inliers / 256, pose = (in-plane rotation from M) o (template rotation), translation from
// A = M_Q^-1 M M_T and the depth ratio. Poses are cam_from_obj in mm (BOP cam_R_m2c / cam_t_m2c).

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "gigapose/estimators/coarse_pose.h"
#include "gigapose/geometry/camera.h"
#include "gigapose/geometry/crop.h"
#include "gigapose/geometry/rigid3.h"
#include "gigapose/mesh/triangle_mesh.h"
#include "gigapose/nn/gigapose_networks.h"
#include "gigapose/pipeline/feature_backend.h"
#include "gigapose/pipeline/onboarding.h"
#include "gigapose/pipeline/template_bank.h"
#include "gigapose/retrieval/local_similarity.h"

namespace gigapose {

struct PoseEstimatorOptions {
  std::string weights;              // weight file (nn/weight_file.h); required by Create()
  NetworkOptions network;           // device (cpu | cuda), bf16, batch size, threads
  OnboardingOptions onboarding;     // template level 1 (162 views), 400 mm, K_T (reference defaults)
  LocalSimilarityOptions similarity;  // k = 5, sim_threshold 0.5, patch_threshold 3 (configs/model/large.yaml)
  CoarsePoseOptions coarse;         // RANSAC 14 px, one correspondence (ObjectPoseRecovery defaults)
  int min_correspondences = 2;      // fewer valid correspondences for the best candidate -> report.success = false
  // Improvement over the reference (1 = the reference; 0 = what the weight file recommends, else 1): the query
  // is also cropped rotated in-plane by k * 360 / N degrees (k = 1..N-1; about the detection box centre, then
  // the tight box and letterbox of the reference crop). Each template keeps its best retrieval score over the
  // N crops; each of the top-K carries the correspondences of its best crop, F_ist runs on that crop and
  // RANSAC's M is mapped back to the detection's crop. It makes retrieval hold at any in-plane angle for an
  // F_ae that is not invariant to it (docs/MODEL.md), for N x the F_ae and retrieval cost.
  int query_rotations = 0;
  // Improvement over the reference (off = the reference): a second pass that undoes the query's in-plane
  // rotation. After the first pass over the query crops, the query is cropped once more for each of the first N
  // distinct in-plane angles of the hypotheses, best first (N = this value; an angle within 10 degrees of one
  // already taken is skipped and the next hypothesis's is tried), rotated back by that angle (the hypothesis's
  // RANSAC similarity's rotation) so that it looks like its template, and retrieval, F_ist and RANSAC run again
  // over all the crops, each template keeping its best score. The first pass's crops and the heads' predictions
  // of its candidates are not recomputed. -1 = what the weight file recommends (else off), 0 = off (the
  // reference), N in [1, similarity.k] = on. Not with the PnP method.
  int canonical_inplane = -1;
  // With canonical_inplane: a hypothesis whose canonical angle lies within this many degrees of the first-pass
  // crop it came from is already seen canonically, so it adds no crop (and when no hypothesis adds one, there is
  // no second pass). 0 = every canonical crop is added. Not in the reference; off by default because at 8 degrees
  // it saved a quarter of a detection's time but cost 1-5 points of top-1 (docs/MODEL.md "Session 13").
  double canonical_reuse_deg = 0;
  // The coarse pose's improvements over the reference, together: coarse.ransac.refine_translation and
  // coarse.recovery.correct_off_axis (each also on when set there). -1 = what the weight file recommends (else
  // off), 0 = off (coarse as given; the reference by default), 1 = on.
  int coarse_improvements = -1;
  // Improvement over the reference (0 = off): a coarse in-plane angle search that replaces query_rotations' ring
  // of crops. At onboarding, angle_search_views of the templates (farthest apart in viewing direction; 0 = all)
  // are each rotated in-plane by N angles (k * 360 / N) and encoded by F_ae at a reduced resolution
  // (angle_search_grid x angle_search_grid cells instead of 16 x 16: the input resized to 16 x grid pixels, so a
  // crop costs about (grid / 16)^2 of a full one). A detection then costs one such F_ae pass of its crop and one
  // search of it among the rotated templates: the angle whose best template scores highest, undone, gives the
  // query crop that looks like the templates. The first pass then runs on crop 0 and the crops at the
  // angle_search_crops best angles (neighbouring angles are one peak). Needs a resnet F_ae and the bank's template
  // crops (OnboardingOptions::keep_crop_png). -1 = what the weight file recommends (else off), 0 = off (the
  // reference), N in [2, 64] = on. Not with the PnP method.
  int angle_search = -1;
  int angle_search_crops = 1;
  int angle_search_grid = 12;
  int angle_search_views = 42;
  // With angle_search: whether the first pass also searches crop 0 (the detection's crop as it is) when the search
  // chose other angles. Crop 0 always stays the detection's frame (M_Q, the report's query crop); not searched, it
  // costs no F_ae, and EstimateReport::query_ae_features stays empty (PoseRefiner computes them). Not in the
  // reference. A crop 0 searched at every angle is a second chance only for queries that sit upright, which makes
  // the in-plane curve peak at 0 degrees: false flattens it and a detection takes 0.79-0.87 x the time, but upright
  // queries lose 2-5 points of top-1 and real LM-O images lose AR (docs/MODEL.md "Session 17"), so true by default.
  bool angle_search_keep_crop0 = true;
  // With angle_search: how the search scores the query against each rotated template. "patch": the retrieval's
  // local similarity (each query patch's best match anywhere on the template, reference §6). "cell": the
  // position-aware CellAlignedScores (retrieval/cell_aligned_similarity.h: each cell against the same cell),
  // which sees where on the crop a feature lies and costs a small fraction of the patch search (docs/MODEL.md
  // "Session 20"). Not in the reference either way.
  std::string angle_search_scoring = "patch";
  // The patch similarities of the retrieval and the angle search in bfloat16 (LocalSimilarityOptions::bf16; not
  // in the reference): 0 = fp32 (the reference), 1 = bf16, -1 = as the networks run (bf16 when
  // NetworkOptions::bf16 or the weight file's "inference_dtype" makes them bf16). similarity.bf16 is ignored. Off by
  // default: with the shipped model it cut a detection's time to 0.86-0.90 x but lost about 0.5 % of the
  // in-plane sweep's top-1 on LM-O and YCB-V (docs/MODEL.md "Session 14").
  int similarity_bf16 = 0;
  void Check() const;
};

// One detection in the query image: a mask, a box, or both (CNOS gives both; the crop uses the box as the
// reference does, and the mask zeroes the background).
struct Detection {
  cv::Mat mask;                           // H x W CV_8U, non-zero = object; empty -> the box is the mask
  std::optional<cv::Rect2d> box_xywh;     // COCO/BOP xywh (px); empty -> tight box of the mask
};

struct PoseHypothesis {
  Rigid3d cam_from_obj;            // mm
  float score = 0;                 // RANSAC inliers / 256 (the reference's pose confidence)
  int template_id = -1;            // the template (view) it came from
  int retrieval_rank = -1;         // its rank in the retrieval top-K
  float retrieval_score = 0;       // LocalSimilarity score of that template
  int num_correspondences = 0;     // valid patch correspondences of the candidate
  int num_inliers = 0;             // RANSAC inliers (excluding the hypothesis itself)
  bool ransac_failed = false;      // the reference's idx_failed (stored, never used to filter)
  // The RANSAC similarity M, template crop -> the detection's query crop (M_Q).
  Eigen::Matrix3d query_crop_from_template_crop = Eigen::Matrix3d::Identity();
  double query_rotation_deg = 0;   // in-plane rotation of the query crop it was found in (query_rotations)
  // Maps the pixels of that crop to the detection's crop (identity for rotation 0).
  Eigen::Matrix3d detection_crop_from_query_crop = Eigen::Matrix3d::Identity();
  // The candidate's patch correspondences (query patches in its query crop) with their predictions, and which of
  // them RANSAC kept (the winning hypothesis and its inliers).
  std::vector<PatchMatch> matches;
  std::vector<uint8_t> inliers;
};

struct EstimateTimings {
  // With the network backend's inter-op workers (NetworkOptions::inter_op) some stages run side by side and count
  // in the one they run beside: crop 0's F_ae and F_ist in preprocess_ms (the angle search), the other crops'
  // F_ist in ae_ms.
  double preprocess_ms = 0;    // masking, crop, normalisation, the angle search
  double ae_ms = 0;            // F_ae of the query
  double retrieval_ms = 0;     // patch similarity + top-K
  double ist_ms = 0;           // F_ist of the query + heads for every correspondence of the K candidates
  double ransac_ms = 0;        // RANSAC + pose recovery of the K candidates
  double total_ms = 0;
};

struct EstimateReport {
  bool success = false;
  std::string failure_reason;                 // why success is false
  std::vector<PoseHypothesis> hypotheses;     // top-K, best first (filled even when success is false)
  BoxXyxy query_box;                          // the crop box in the image
  Eigen::Matrix3d query_crop_from_image = Eigen::Matrix3d::Identity();  // M_Q
  cv::Mat query_crop_rgb;                     // 224 x 224 CV_8UC3, the masked letterboxed query (visualisation)
  std::vector<float> query_ae_features;       // [ae_dim, 16, 16] F_ae of the query crop (PoseRefiner reuses it);
                                              // empty when crop 0 was not searched (angle_search_keep_crop0)
  std::vector<uint8_t> query_patch_mask;      // 256, 1 = the query patch is inside the mask
  cv::Mat query_crop_mask;                    // 224 x 224 CV_8U 0/1, the mask of the query crop
  int query_rotations = 1;                    // query crops used (PoseEstimatorOptions::query_rotations)
  // The angles (degrees, [0, 360)) of the query crops the angle search chose, best first (the query rotated by
  // them looks like the templates); empty without the angle search.
  std::vector<double> angle_search_deg;
  EstimateTimings timings;
};

class PoseEstimator {
 public:
  // Loads the networks of options.weights. Throws naming the file on a bad weight file.
  static std::unique_ptr<PoseEstimator> Create(const PoseEstimatorOptions& options);
  // Uses a given feature backend (the oracle, tests).
  static std::unique_ptr<PoseEstimator> Create(const PoseEstimatorOptions& options,
                                               std::shared_ptr<FeatureBackend> backend);

  // Renders and encodes the templates of `mesh` (mm). `mesh_path` is recorded and hashed. With the angle search
  // on it also builds the bank's search index (Prepare; report->search_index_seconds, included in the total).
  TemplateBank Onboard(const TriangleMesh& mesh, const std::string& mesh_path = "",
                       OnboardingReport* report = nullptr);
  // Builds the template indices Estimate uses for `bank` now, rather than at its first detection (a bank loaded
  // from a file); returns the seconds it took (next to none when they were built already). Throws as Estimate
  // would (a bank without template crops, a backend without the angle search).
  double Prepare(const TemplateBank& bank);

  // Estimates the pose of the bank's object in `rgb` (H x W CV_8UC3, RGB). Throws gigapose::Error on bad input
  // (empty or all-zero mask, box outside the image, mask/image size mismatch, bad camera, a bank made with other
  // features); returns success = false with a reason when there are too few correspondences.
  EstimateReport Estimate(const cv::Mat& rgb, const Detection& detection, const CameraIntrinsics& camera,
                          const TemplateBank& bank);

  FeatureBackend& backend() { return *backend_; }
  const PoseEstimatorOptions& options() const { return options_; }
  // The number of query crops Estimate uses (options.query_rotations, or the backend's recommendation) when
  // angle_search() is 0; the angle search replaces them.
  int query_rotations() const;
  // The canonical crops of Estimate's second pass, 0 = no second pass (options.canonical_inplane, or the
  // backend's recommendation).
  int canonical_crops() const;
  // The angles of the coarse in-plane angle search, 0 = none (options.angle_search, or the backend's
  // recommendation).
  int angle_search() const;
  // The similarity options of the searches: options.similarity with similarity_bf16 applied.
  LocalSimilarityOptions similarity_options() const;
  // The coarse pose options Estimate uses: options.coarse with coarse_improvements applied.
  CoarsePoseOptions coarse_options() const;
  // The search indices of at most this many banks are kept (the least recently used is dropped first): about
  // 20 MB per bank for the retrieval's and 40 MB for the angle search's (162 templates, D = 192, fp32
  // similarities; half that with bf16 ones), so that a bop-infer run over T-LESS's 30 objects keeps all of them
  // and a loop over more objects stays bounded.
  static constexpr int kMaxCachedBanks = 32;

 private:
  struct Query;
  struct Retrieval;
  PoseEstimator(const PoseEstimatorOptions& options, std::shared_ptr<FeatureBackend> backend);
  struct CachedIndex;
  // The index in `cache` for `bank`, made by `build` when missing or stale (see indices_).
  const TemplateIndex& CachedIndexFor(std::map<const float*, CachedIndex>* cache, const TemplateBank& bank,
                                      const std::function<std::unique_ptr<TemplateIndex>()>& build);
  const TemplateIndex& IndexFor(const TemplateBank& bank);
  // The angle search's index: the rotated copies of the search views, entry k * views + v = view v rotated by
  // k * 360 / angle_search() degrees (F_ae on angle_search_grid cells), built once per bank.
  const TemplateIndex& AngleSearchIndexFor(const TemplateBank& bank);
  // angle_search: the in-plane angles (rad) of the angle_search_crops query crops that best undo the query's
  // rotation (the angles whose best rotated template scores highest, negated), best first.
  // With a backend that runs tasks side by side, crop 0's F_ae and F_ist are computed beside the search
  // (EncodeCrops).
  std::vector<double> SearchInplaneAngles(Query* query, const TemplateBank& bank);
  // F_ae of the crops not encoded yet (zeros for a skipped crop 0) and, with `with_ist`, the F_ist of every
  // crop without it (RegressCandidates needs it for each crop a candidate uses, most of them), side by side
  // with each other and with `beside` when the backend can (FeatureBackend::RunConcurrently); the same features
  // either way.
  void EncodeCrops(Query* query, bool with_ist, const std::function<void()>& beside = nullptr);
  // F_ist of the given crops (one backend call), into query->ist.
  void EncodeIst(Query* query, const std::vector<int>& crops);
  Query PrepareQuery(const cv::Mat& rgb, const Detection& detection, const TemplateBank& bank, EstimateReport* report);
  // Appends the query cropped rotated in-plane by `angle` (rad, about the detection box centre).
  static void AddRotatedCrop(double angle, Query* query);
  // Computes F_ae (EncodeCrops) and the search of the crops not searched yet (kept in *query), and merges all
  // crops' searches.
  Retrieval Retrieve(Query* query, const TemplateBank& bank, EstimateReport* report);
  // F_ist (of the crops not encoded yet, kept in *query) and the heads of the candidates' correspondences.
  std::vector<CoarseCandidate> RegressCandidates(Query* query, const Retrieval& retrieval,
                                                 const CameraIntrinsics& camera, const TemplateBank& bank);
  // Retrieval, F_ist and RANSAC over the query's crops: sets report->hypotheses, adds to the stage timings. A
  // second call after crops were added computes the networks and the search of the added crops only.
  void EstimateFromQuery(Query* query, const CameraIntrinsics& camera, const TemplateBank& bank,
                         EstimateReport* report);

  PoseEstimatorOptions options_;
  std::shared_ptr<FeatureBackend> backend_;
  // Search indices of the banks seen so far, keyed by the address of their feature storage. A bank freed and
  // another allocated at the same address (one object after the other in a loop) must not get the old index:
  // each entry also holds a fingerprint of the features it was built from (BankFingerprint), checked on use.
  struct CachedIndex {
    uint64_t fingerprint = 0;
    int bank_templates = 0, bank_ae_dim = 0;
    uint64_t last_use = 0;
    std::unique_ptr<TemplateIndex> index;
  };
  std::map<const float*, CachedIndex> indices_;
  std::map<const float*, CachedIndex> angle_search_indices_;  // the same for AngleSearchIndexFor
  uint64_t index_uses_ = 0;  // CachedIndex::last_use clock
};

}  // namespace gigapose
