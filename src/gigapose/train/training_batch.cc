#include "gigapose/train/training_batch.h"

#include <cmath>
#include <random>

#include "gigapose/geometry/patch_grid.h"
#include "gigapose/pipeline/rotated_crop.h"
#include "gigapose/retrieval/local_similarity.h"
#include "gigapose/util/check.h"

namespace gigapose {
namespace {

// CLIP normalisation (configs/data/transform.yaml) of 224 x 224 RGB crops, already masked (black background).
torch::Tensor CropsToTensor(const std::vector<const cv::Mat*>& crops) {
  static const float kMean[3] = {0.48145466f, 0.4578275f, 0.40821073f};
  static const float kStd[3] = {0.26862954f, 0.26130258f, 0.27577711f};
  const int64_t b = static_cast<int64_t>(crops.size());
  torch::Tensor out = torch::empty({b, 3, 224, 224}, torch::kFloat32);
  float* data = out.data_ptr<float>();
  for (int64_t i = 0; i < b; ++i) {
    const cv::Mat& rgb = *crops[i];
    GP_CHECK(rgb.rows == 224 && rgb.cols == 224 && rgb.type() == CV_8UC3) << "CollateBatch: crops must be 224x224 RGB";
    for (int c = 0; c < 3; ++c) {
      float* plane = data + (i * 3 + c) * 224 * 224;
      for (int y = 0; y < 224; ++y) {
        const cv::Vec3b* row = rgb.ptr<cv::Vec3b>(y);
        for (int x = 0; x < 224; ++x) plane[y * 224 + x] = (row[x][c] / 255.0f - kMean[c]) / kStd[c];
      }
    }
  }
  return out;
}

torch::Tensor ImagesToTensor(const std::vector<TrainingPair>& pairs, bool query) {
  std::vector<const cv::Mat*> crops;
  for (const TrainingPair& pair : pairs) crops.push_back(query ? &pair.query_rgb : &pair.template_rgb);
  return CropsToTensor(crops);
}

// The reference's layout of a batch's patch pairs: grid^2 slots per pair (slot = the query patch's index), the
// (x, y) cells of each side, (-1, -1) where there is no match. templ_points, query_points: B x 256 x 2 int64.
void PointLayout(const std::vector<const std::vector<PatchMatch>*>& matches, torch::Tensor* templ_points,
                 torch::Tensor* query_points) {
  const int64_t b = static_cast<int64_t>(matches.size());
  *templ_points = torch::full({b, kPatchCount, 2}, -1, torch::kInt64);
  *query_points = torch::full({b, kPatchCount, 2}, -1, torch::kInt64);
  auto tp = templ_points->accessor<int64_t, 3>();
  auto qp = query_points->accessor<int64_t, 3>();
  for (int64_t i = 0; i < b; ++i) {
    for (const PatchMatch& m : *matches[i]) {
      const int64_t k = m.query.index();
      GP_CHECK(k >= 0 && k < kPatchCount) << "CollateBatch: query patch (" << m.query.x << ", " << m.query.y
                                          << ") off the grid";
      tp[i][k][0] = m.templ.x;
      tp[i][k][1] = m.templ.y;
      qp[i][k][0] = m.query.x;
      qp[i][k][1] = m.query.y;
    }
  }
}

// The rotated template copies of a batch (TrainingBatch::rotated_*): the angle is drawn from the pair's seed, so a
// pair read back from the cache gets the same copy.
void AddRotatedTemplates(const std::vector<TrainingPair>& pairs, TrainingBatch* batch) {
  std::vector<RotatedCrop> copies;
  for (const TrainingPair& pair : pairs) {
    std::mt19937_64 rng(pair.seed ^ 0x9e3779b97f4a7c15ULL);
    const double angle = std::uniform_real_distribution<double>(0, 2 * M_PI)(rng);
    copies.push_back(RotateCrop(pair.template_rgb, pair.template_mask, angle));
  }
  std::vector<const cv::Mat*> crops;
  std::vector<const std::vector<PatchMatch>*> matches;
  for (const RotatedCrop& copy : copies) {
    crops.push_back(&copy.rgb);
    matches.push_back(&copy.matches);
  }
  batch->rotated_images = CropsToTensor(crops);
  PointLayout(matches, &batch->rotated_source_points, &batch->rotated_points);
}

// The angle-ranking copies of a batch (TrainingBatch::angle_copy_*, LossOptions::angle_rank_weight). The pair's
// GT angle theta (R_Q R_T^T about the camera axis) turns the template's +x towards +y, the convention of
// RotateCrop, so the template turned by theta looks like the query.
void AddAngleCopies(const std::vector<TrainingPair>& pairs, const AngleCopies& options, TrainingBatch* batch) {
  const int64_t b = static_cast<int64_t>(pairs.size()), k = options.count, g = options.grid;
  const double step = options.step_deg * M_PI / 180.0;
  batch->angle_copy_angles = torch::empty({b, k}, torch::kFloat64);
  batch->angle_copy_cells = torch::empty({b, k, g * g}, torch::kBool);
  batch->query_cells = torch::empty({b, g * g}, torch::kBool);
  auto angles = batch->angle_copy_angles.accessor<double, 2>();
  auto copy_cells = batch->angle_copy_cells.accessor<bool, 3>();
  auto query_cells = batch->query_cells.accessor<bool, 2>();
  std::vector<cv::Mat> rgbs;
  for (int64_t i = 0; i < b; ++i) {
    const TrainingPair& pair = pairs[i];
    std::mt19937_64 rng(pair.seed ^ 0x2545f4914f6cdd1dULL);
    std::uniform_real_distribution<double> u(0, 1);
    const double first = pair.inplane_angle + (u(rng) - 0.5) * step;
    for (int64_t j = 0; j < k; ++j) {
      double angle = first;
      if (j == 1) angle = first + step;
      if (j == 2) angle = first - step;
      if (j >= 3) angle = first + 2 * step + u(rng) * (2 * M_PI - 4 * step);
      angles[i][j] = angle;
      RotatedCrop copy = RotateCrop(pair.template_rgb, pair.template_mask, angle);
      const std::vector<uint8_t> cells = PatchMaskFromImageMask(copy.mask, static_cast<int>(g));
      for (int64_t c = 0; c < g * g; ++c) copy_cells[i][j][c] = cells[c] != 0;
      rgbs.push_back(std::move(copy.rgb));
    }
    const std::vector<uint8_t> cells = PatchMaskFromImageMask(pair.query_mask, static_cast<int>(g));
    for (int64_t c = 0; c < g * g; ++c) query_cells[i][c] = cells[c] != 0;
  }
  std::vector<const cv::Mat*> crops;
  for (const cv::Mat& rgb : rgbs) crops.push_back(&rgb);
  batch->angle_copy_images = CropsToTensor(crops);
}

}  // namespace

TrainingBatch CollateBatch(const std::vector<TrainingPair>& pairs, bool rotated_templates,
                           const AngleCopies& angle_copies) {
  GP_CHECK(!pairs.empty()) << "CollateBatch: empty batch";
  const int64_t b = static_cast<int64_t>(pairs.size());
  TrainingBatch batch;
  batch.template_images = ImagesToTensor(pairs, false);
  batch.query_images = ImagesToTensor(pairs, true);
  std::vector<const std::vector<PatchMatch>*> matches;
  for (const TrainingPair& pair : pairs) matches.push_back(&pair.correspondences.matches);
  PointLayout(matches, &batch.template_points, &batch.query_points);
  batch.gt_scale = torch::empty({b}, torch::kFloat32);
  batch.gt_inplane = torch::empty({b}, torch::kFloat32);
  for (int64_t i = 0; i < b; ++i) {
    batch.gt_scale[i] = static_cast<float>(pairs[i].relative_scale);
    batch.gt_inplane[i] = static_cast<float>(pairs[i].inplane_angle);
  }
  if (rotated_templates) AddRotatedTemplates(pairs, &batch);
  if (angle_copies.count > 0) AddAngleCopies(pairs, angle_copies, &batch);
  return batch;
}

}  // namespace gigapose
