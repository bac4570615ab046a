#include "gigapose/train/pair_sampler.h"

#include <iostream>

#include <gtest/gtest.h>

#include "gigapose/geometry/template_poses.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"
#include "gigapose/util/timer.h"

namespace gigapose {
namespace {

// Boxes of different proportions with random per-vertex colours, normalised to a 150 mm diagonal.
// `extra` more boxes of other proportions follow the first four.
std::shared_ptr<const MeshSource> TestMeshes(int extra = 0) {
  std::vector<TriangleMesh> meshes;
  cv::RNG rng(3);
  std::vector<Eigen::Vector3f> sizes = {Eigen::Vector3f(90, 60, 40), Eigen::Vector3f(40, 40, 120),
                                        Eigen::Vector3f(100, 100, 20), Eigen::Vector3f(70, 50, 50)};
  for (int i = 0; i < extra; ++i) sizes.emplace_back(30 + 10 * i, 80 - 5 * i, 40 + 7 * i);
  for (const Eigen::Vector3f& size : sizes) {
    TriangleMesh mesh = MakeBoxMesh(size);
    mesh.colors.resize(mesh.vertices.size());
    for (auto& c : mesh.colors) c = Eigen::Vector3f(rng.uniform(0.f, 1.f), rng.uniform(0.f, 1.f), rng.uniform(0.f, 1.f));
    NormalizeMesh(&mesh, 150.0);
    meshes.push_back(std::move(mesh));
  }
  return std::make_shared<InMemoryMeshSource>(std::move(meshes));
}

bool SameImage(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

TEST(PairSampler, PairsAreConsistentAndDeterministic) {
  PairSampler sampler(TestMeshes(), PairSamplerOptions());
  const std::vector<Rigid3d> templates = TemplatePoses(1, 400);
  int occluded = 0;
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    const TrainingPair pair = sampler.Sample(seed);
    ASSERT_EQ(pair.query_rgb.rows, 224);
    ASSERT_EQ(pair.template_rgb.cols, 224);
    EXPECT_GE(pair.correspondences.num_valid(), PairSamplerOptions().min_correspondences);
    EXPECT_GT(pair.visible_fraction, 0.1);
    occluded += pair.visible_fraction < 0.99;
    EXPECT_EQ(pair.template_index, NearestTemplateIndex(templates, pair.query.cam_from_obj.rotation));
    EXPECT_GE(pair.inplane_angle, 0);
    EXPECT_LT(pair.inplane_angle, 2 * M_PI);
    EXPECT_GT(pair.relative_scale, 0.05);
    EXPECT_LT(pair.relative_scale, 20);
    // The masked query crop is black outside its mask.
    cv::Mat outside;
    cv::bitwise_not(pair.query_mask, outside);
    cv::Mat rgb_outside = cv::Mat::zeros(pair.query_rgb.size(), CV_8UC3);
    pair.query_rgb.copyTo(rgb_outside, outside);
    EXPECT_EQ(cv::countNonZero(rgb_outside.reshape(1)), 0);
  }
  EXPECT_GT(occluded, 0) << "no pair had an occluder";
  const TrainingPair a = sampler.Sample(99), b = sampler.Sample(99);
  EXPECT_TRUE(SameImage(a.query_rgb, b.query_rgb));
  EXPECT_TRUE(SameImage(a.template_rgb, b.template_rgb));
  ASSERT_EQ(a.correspondences.num_valid(), b.correspondences.num_valid());
  for (int i = 0; i < a.correspondences.num_valid(); ++i) {
    EXPECT_EQ(a.correspondences.matches[i].templ, b.correspondences.matches[i].templ);
    EXPECT_EQ(a.correspondences.matches[i].query, b.correspondences.matches[i].query);
  }
  EXPECT_EQ(a.relative_scale, b.relative_scale);
  const TrainingPair c = sampler.Sample(100);
  EXPECT_FALSE(SameImage(a.query_rgb, c.query_rgb));
}

// With more meshes than the renderer keeps (max_uploaded_meshes at its minimum, 2 + max_occluders), uploading a
// scene's later mesh must not remove an earlier one of the same scene (a FIFO did: "instance 0 refers to mesh id
// ..., which was not added", after 174 steps of a 1018-mesh corpus with a capacity of 800); and the pairs are the
// ones an unlimited renderer gives.
TEST(PairSampler, FewUploadSlotsGiveTheSamePairs) {
  PairSamplerOptions few;
  few.max_occluders = 2;
  few.occluder_probability = 1.0;
  few.max_uploaded_meshes = 2 + few.max_occluders;
  PairSamplerOptions many = few;
  many.max_uploaded_meshes = 64;
  PairSampler limited(TestMeshes(/*extra=*/6), few), unlimited(TestMeshes(/*extra=*/6), many);
  for (uint64_t seed = 1; seed <= 24; ++seed) {
    const TrainingPair a = limited.Sample(seed), b = unlimited.Sample(seed);
    EXPECT_TRUE(SameImage(a.query_rgb, b.query_rgb)) << "seed " << seed;
    EXPECT_EQ(a.template_index, b.template_index);
  }
}

TEST(PairSampler, QueueIsDeterministicWhateverTheThreadsAndReportsRate) {
  const auto meshes = TestMeshes();
  PairSamplerOptions options;
  PairQueueOptions queue_options;
  queue_options.num_workers = 2;
  queue_options.capacity = 4;
  Timer timer;
  std::vector<TrainingPair> from_queue;
  double rate = 0;
  {
    PairQueue queue(meshes, options, queue_options, /*seed=*/5, /*first_index=*/3);
    for (int i = 0; i < 8; ++i) from_queue.push_back(queue.Next());
    rate = queue.SamplesPerSecond();
    EXPECT_EQ(queue.next_index(), 11u);
  }
  std::cerr << "pair generation: " << rate << " samples/s with 2 workers (" << timer.ElapsedSeconds() << " s)\n";
  EXPECT_GT(rate, 0);
  PairSampler sampler(meshes, options);
  for (int i = 0; i < 8; ++i) {
    const TrainingPair expected = sampler.Sample(SampleSeed(5, 3 + i));
    EXPECT_EQ(from_queue[i].seed, expected.seed);
    EXPECT_TRUE(SameImage(from_queue[i].query_rgb, expected.query_rgb)) << i;
    ASSERT_EQ(from_queue[i].correspondences.num_valid(), expected.correspondences.num_valid());
    for (int k = 0; k < expected.correspondences.num_valid(); ++k) {
      EXPECT_EQ(from_queue[i].correspondences.matches[k].query, expected.correspondences.matches[k].query);
    }
  }
}

// PairSamplerOptions::other_views: templates of the pair's object from at least other_view_min_deg away,
// rendered as its template is; the rest of the pair is the pair drawn without them.
TEST(PairSampler, OtherViewsAreTheSameObjectFromOtherDirections) {
  PairSamplerOptions with_views;
  with_views.other_views = 3;
  with_views.other_view_min_deg = 40;
  const auto meshes = TestMeshes();
  PairSampler plain(meshes, PairSamplerOptions()), sampler(meshes, with_views);
  const std::vector<Rigid3d> templates = TemplatePoses(1, 400);
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    const TrainingPair a = plain.Sample(seed), b = sampler.Sample(seed);
    EXPECT_TRUE(a.other_views.empty());
    EXPECT_TRUE(SameImage(a.query_rgb, b.query_rgb)) << "seed " << seed;
    EXPECT_TRUE(SameImage(a.template_rgb, b.template_rgb));
    ASSERT_EQ(b.other_views.size(), 3u);
    for (const TrainingPair::OtherView& view : b.other_views) {
      EXPECT_GE(ViewingAngleDeg(templates[view.template_index].rotation, templates[b.template_index].rotation), 40);
      ASSERT_EQ(view.rgb.size(), cv::Size(224, 224));
      EXPECT_GT(cv::countNonZero(view.mask), 1000) << "the object, cropped on its tight box";
      EXPECT_NE(view.template_index, b.template_index);
    }
    EXPECT_NE(b.other_views[0].template_index, b.other_views[1].template_index);
  }
  with_views.other_view_min_deg = 180;
  EXPECT_THROW(with_views.Check(), gigapose::Error);
}

// The pair cache's file: everything training reads comes back, other views included; a file of version 01 (before
// other views: no count at its end) still reads.
TEST(PairSampler, PairFilesKeepWhatTrainingReadsAndVersion01StillReads) {
  PairSamplerOptions options;
  options.other_views = 2;
  PairSampler sampler(TestMeshes(), options);
  const TrainingPair pair = sampler.Sample(7);
  const std::string dir = testing::CreateTestDir();
  const std::string path = JoinPaths(dir, "7.pair");
  WritePairFile(path, pair);
  const TrainingPair back = ReadPairFile(path);
  EXPECT_EQ(back.seed, pair.seed);
  EXPECT_EQ(back.template_index, pair.template_index);
  EXPECT_EQ(back.inplane_angle, pair.inplane_angle);
  EXPECT_EQ(back.relative_scale, pair.relative_scale);
  EXPECT_TRUE(SameImage(back.query_rgb, pair.query_rgb));
  EXPECT_TRUE(SameImage(back.template_mask, pair.template_mask));
  ASSERT_EQ(back.correspondences.num_valid(), pair.correspondences.num_valid());
  ASSERT_EQ(back.other_views.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(back.other_views[i].template_index, pair.other_views[i].template_index);
    EXPECT_TRUE(SameImage(back.other_views[i].rgb, pair.other_views[i].rgb));
    EXPECT_TRUE(SameImage(back.other_views[i].mask, pair.other_views[i].mask));
  }
  // Version 01: the same bytes without other views, "01" in the magic, no trailing count.
  TrainingPair without = pair;
  without.other_views.clear();
  WritePairFile(path, without);
  std::vector<char> bytes = ReadBinaryFile(path);
  ASSERT_EQ(bytes[7], '2');
  bytes[7] = '1';
  bytes.resize(bytes.size() - 4);
  WriteBinaryFile(path, bytes.data(), bytes.size());
  const TrainingPair old = ReadPairFile(path);
  EXPECT_TRUE(old.other_views.empty());
  EXPECT_TRUE(SameImage(old.template_rgb, pair.template_rgb));
  bytes[7] = '9';
  WriteBinaryFile(path, bytes.data(), bytes.size());
  EXPECT_THROW(ReadPairFile(path), gigapose::Error) << "an unknown version";
}

TEST(PairSampler, RejectsImpossibleOptions) {
  PairSamplerOptions options;
  options.fx_min = -1;
  EXPECT_THROW(options.Check(), gigapose::Error);
  options = PairSamplerOptions();
  options.min_correspondences = 300;  // more than the 256 patches: every attempt fails
  options.max_attempts = 2;
  PairSampler sampler(TestMeshes(), options);
  EXPECT_THROW(sampler.Sample(1), gigapose::Error);
}

}  // namespace
}  // namespace gigapose
