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
  const int64_t m = options.other_views ? static_cast<int64_t>(pairs[0].other_views.size()) : 0;
  const std::vector<int> steps = OtherViewSteps(options);
  const int64_t a = static_cast<int64_t>(steps.size());
  GP_CHECK(!options.other_views || (m > 0 && a >= 1))
      << "CollateBatch: other views asked for, but the pairs have none (PairSamplerOptions::other_views)";
  batch->angle_copy_angles = torch::empty({b, k}, torch::kFloat64);
  batch->angle_copy_cells = torch::empty({b, k, g * g}, torch::kBool);
  batch->query_cells = torch::empty({b, g * g}, torch::kBool);
  auto angles = batch->angle_copy_angles.accessor<double, 2>();
  auto copy_cells = batch->angle_copy_cells.accessor<bool, 3>();
  auto query_cells = batch->query_cells.accessor<bool, 2>();
  if (m > 0) {
    batch->other_view_angles = torch::empty({b, m, a}, torch::kFloat64);
    batch->other_view_cells = torch::empty({b, m, a, g * g}, torch::kBool);
  }
  std::vector<cv::Mat> rgbs, other_rgbs;
  for (int64_t i = 0; i < b; ++i) {
    const TrainingPair& pair = pairs[i];
    std::mt19937_64 rng(pair.seed ^ 0x2545f4914f6cdd1dULL);
    std::uniform_real_distribution<double> u(0, 1);
    const double first = pair.inplane_angle + (u(rng) - 0.5) * step;
    RotatedCrop copy0;
    for (int64_t j = 0; j < k; ++j) {
      double angle = first;
      if (j == 1) angle = first + step;
      if (j == 2) angle = first - step;
      if (j >= 3) angle = first + 2 * step + u(rng) * (2 * M_PI - 4 * step);
      angles[i][j] = angle;
      RotatedCrop copy = RotateCrop(pair.template_rgb, pair.template_mask, angle);
      const std::vector<uint8_t> cells = PatchMaskFromImageMask(copy.mask, static_cast<int>(g));
      for (int64_t c = 0; c < g * g; ++c) copy_cells[i][j][c] = cells[c] != 0;
      if (j == 0) copy0 = copy;
      rgbs.push_back(std::move(copy.rgb));
    }
    const std::vector<uint8_t> cells = PatchMaskFromImageMask(pair.query_mask, static_cast<int>(g));
    for (int64_t c = 0; c < g * g; ++c) query_cells[i][c] = cells[c] != 0;
    if (m == 0) continue;
    GP_CHECK(static_cast<int64_t>(pair.other_views.size()) == m)
        << "CollateBatch: pair " << i << " has " << pair.other_views.size() << " other views, pair 0 has " << m;
    auto other_angles = batch->other_view_angles.accessor<double, 3>();
    auto other_cells = batch->other_view_cells.accessor<bool, 4>();
    for (int64_t v = 0; v < m; ++v) {
      for (int64_t j = 0; j < a; ++j) {
        const double angle = first + static_cast<double>(steps[j]) * step;
        other_angles[i][v][j] = angle;
        RotatedCrop turned = RotateCrop(pair.other_views[v].rgb, pair.other_views[v].mask, angle);
        const bool alike = LooksAlike(turned.rgb, turned.mask, copy0.rgb, copy0.mask);
        const std::vector<uint8_t> turned_cells = PatchMaskFromImageMask(turned.mask, static_cast<int>(g));
        for (int64_t c = 0; c < g * g; ++c) other_cells[i][v][j][c] = !alike && turned_cells[c] != 0;
        other_rgbs.push_back(std::move(turned.rgb));
      }
    }
  }
  std::vector<const cv::Mat*> crops;
  for (const cv::Mat& rgb : rgbs) crops.push_back(&rgb);
  batch->angle_copy_images = CropsToTensor(crops);
  if (m == 0) return;
  crops.clear();
  for (const cv::Mat& rgb : other_rgbs) crops.push_back(&rgb);
  batch->other_view_images = CropsToTensor(crops);
}

}  // namespace

std::vector<int> OtherViewSteps(const AngleCopies& copies) {
  const int s = static_cast<int>(std::lround(360.0 / copies.step_deg));
  GP_CHECK(s >= 3) << "AngleCopies: step_deg " << copies.step_deg << " leaves fewer than 3 angles";
  GP_CHECK(copies.other_view_angles >= 0 && copies.other_view_angles != 1)
      << "AngleCopies.other_view_angles must be 0 or >= 2, got " << copies.other_view_angles;
  std::vector<int> steps;
  if (copies.other_view_angles == 0 || copies.other_view_angles >= s - 1) {
    for (int j = 1; j < s; ++j) steps.push_back(j);
    return steps;
  }
  const int a = copies.other_view_angles;
  for (int i = 0; i < a; ++i) steps.push_back(static_cast<int>(std::lround(1 + i * (s - 2.0) / (a - 1))));
  return steps;
}

bool LooksAlike(const cv::Mat& rgb_a, const cv::Mat& mask_a, const cv::Mat& rgb_b, const cv::Mat& mask_b) {
  GP_CHECK(rgb_a.size() == rgb_b.size() && mask_a.size() == mask_b.size() && rgb_a.size() == mask_a.size() &&
           rgb_a.type() == CV_8UC3 && rgb_b.type() == CV_8UC3 && mask_a.type() == CV_8U && mask_b.type() == CV_8U)
      << "LooksAlike: two crops of one size (RGB CV_8UC3, mask CV_8U) needed";
  int intersection = 0, union_count = 0;
  double difference = 0;
  for (int y = 0; y < rgb_a.rows; ++y) {
    const cv::Vec3b* pa = rgb_a.ptr<cv::Vec3b>(y);
    const cv::Vec3b* pb = rgb_b.ptr<cv::Vec3b>(y);
    const uint8_t* ma = mask_a.ptr<uint8_t>(y);
    const uint8_t* mb = mask_b.ptr<uint8_t>(y);
    for (int x = 0; x < rgb_a.cols; ++x) {
      const bool ina = ma[x] != 0, inb = mb[x] != 0;
      if (!ina && !inb) continue;
      ++union_count;
      intersection += ina && inb;
      for (int c = 0; c < 3; ++c) difference += std::abs(static_cast<int>(pa[x][c]) - static_cast<int>(pb[x][c]));
    }
  }
  if (union_count == 0) return true;
  const double iou = static_cast<double>(intersection) / union_count;
  return iou >= 0.85 && difference / (3.0 * union_count) <= 20.0;
}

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
