#include "gigapose/train/trainer.h"

#include <cmath>
#include <csignal>
#include <cstdio>
#include <map>
#include <set>

#include <gtest/gtest.h>

#include "gigapose/nn/random_weights_testing.h"
#include "gigapose/nn/weight_file.h"
#include "gigapose/retrieval/local_similarity.h"
#include "gigapose/train/train_testing.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

// Tiny networks, small renders and procedural boxes: seconds per step on 2 cores.
TrainOptions TinyOptions() {
  TrainOptions o = testing::SmallBoxPairsOptions();
  o.architecture = ToJson(testing::TinyNetworkArchitecture());
  o.batch_size = 2;
  o.steps = 4;
  o.lr_ae = 1e-3;
  o.lr_ist = 1e-3;
  o.lr_warmup_steps = 0;
  o.num_threads = 2;
  o.checkpoint_every = 2;
  o.log_every = 1;
  o.progress_bar = false;
  o.queue.num_workers = 1;
  o.queue.capacity = 4;
  return o;
}

TEST(Trainer, SplitCorpusIsDisjointDeterministicAndIndependentOfTheTrainingSeed) {
  std::vector<CorpusEntry> entries(50);
  for (int i = 0; i < 50; ++i) entries[i].id = "mesh_" + std::to_string(i);
  const CorpusSplit a = SplitCorpus(entries, 7), b = SplitCorpus(entries, 7);
  ASSERT_EQ(a.train.size(), 43u);
  ASSERT_EQ(a.holdout.size(), 7u);
  std::set<std::string> train_ids, holdout_ids;
  for (size_t i = 0; i < a.train.size(); ++i) {
    train_ids.insert(a.train[i].id);
    EXPECT_EQ(a.train[i].id, b.train[i].id);
  }
  for (size_t i = 0; i < a.holdout.size(); ++i) {
    holdout_ids.insert(a.holdout[i].id);
    EXPECT_EQ(a.holdout[i].id, b.holdout[i].id);
    EXPECT_EQ(train_ids.count(a.holdout[i].id), 0u) << a.holdout[i].id << " is in both parts";
  }
  EXPECT_EQ(train_ids.size() + holdout_ids.size(), 50u);
  // Not simply the last entries of the corpus order (a fixed shuffle spreads the libraries).
  int tail = 0;
  for (const auto& id : holdout_ids) tail += (std::stoi(id.substr(5)) >= 43);
  EXPECT_LT(tail, 7);
  EXPECT_EQ(SplitCorpus(entries, 0).train.size(), 50u);
  EXPECT_THROW(SplitCorpus(entries, 50), gigapose::Error);
}

// The pair cache's folder per data stream: the other-view options enter its key only when other views are
// rendered, so that the streams cached before they existed keep their folders.
TEST(Trainer, DataStreamKeyNamesOtherViewsOnlyWhenRendered) {
  TrainOptions o = TinyOptions();
  const std::string plain = DataStreamKey(o);
  o.sampler.other_view_min_deg = 45;
  EXPECT_EQ(DataStreamKey(o), plain);
  o.sampler.other_views = 2;
  const std::string with_views = DataStreamKey(o);
  EXPECT_NE(with_views, plain);
  o.sampler.other_view_min_deg = 30;
  EXPECT_NE(DataStreamKey(o), with_views);
  o.lr_ae = 0.5;
  EXPECT_EQ(DataStreamKey(o), DataStreamKey([&] { TrainOptions p = o; p.lr_ae = 1e-4; return p; }()))
      << "what does not change the pairs does not change the key";
}

TEST(Trainer, OptionsRejectUnknownKeysAndImpossibleValues) {
  const TrainOptions o = TinyOptions();
  const nlohmann::json j = ToJson(o);
  EXPECT_EQ(ToJson(TrainOptionsFromJson(j)), j);
  auto with = [&](const std::string& key, const nlohmann::json& value) {
    nlohmann::json k = j;
    k[key] = value;
    return k;
  };
  EXPECT_THROW(TrainOptionsFromJson(with("batch_size", 0)), gigapose::Error);
  EXPECT_THROW(TrainOptionsFromJson(with("lr_ae", -1e-5)), gigapose::Error);
  EXPECT_THROW(TrainOptionsFromJson(with("steps", -1)), gigapose::Error);
  EXPECT_THROW(TrainOptionsFromJson(with("bogus", 1)), gigapose::Error);
  EXPECT_THROW(TrainOptionsFromJson(with("corpus_holdout", -1)), gigapose::Error);
  EXPECT_THROW(TrainOptionsFromJson(with("mesh_cache_capacity", 0)), gigapose::Error);
  nlohmann::json holdout_val = j;  // held-out validation without held-out meshes
  holdout_val["validation"]["source"] = "corpus_holdout";
  EXPECT_THROW(TrainOptionsFromJson(holdout_val), gigapose::Error);
  holdout_val["validation"]["source"] = "elsewhere";
  EXPECT_THROW(TrainOptionsFromJson(holdout_val), gigapose::Error);
  EXPECT_THROW(TrainOptionsFromJson(with("batch_size", "twelve")), gigapose::Error);
  EXPECT_THROW(TrainOptionsFromJson(with("mesh_source", "ycbv")), gigapose::Error);
  nlohmann::json nested = j;
  nested["sampler"]["bogus"] = 1;
  EXPECT_THROW(TrainOptionsFromJson(nested), gigapose::Error);
  nested = j;
  nested["queue"]["num_workers"] = 0;
  EXPECT_THROW(TrainOptionsFromJson(nested), gigapose::Error);
  nested = j;
  nested["loss"]["inplane_norm_weight"] = -1;
  EXPECT_THROW(TrainOptionsFromJson(nested), gigapose::Error);
  EXPECT_THROW(TrainOptionsFromJson(with("init_weights_keep_random", {"ist.regressor."})), gigapose::Error)
      << "keep_random without init_weights";
  // Defaults are the reference's.
  const TrainOptions d;
  EXPECT_EQ(d.batch_size, 12);
  EXPECT_DOUBLE_EQ(d.lr_ae, 1e-5);
  EXPECT_DOUBLE_EQ(d.lr_ist, 1e-4);
  EXPECT_DOUBLE_EQ(d.weight_decay, 5e-4);
  EXPECT_EQ(d.lr_warmup_steps, 200);
}

// init_weights loads every tensor except those under an init_weights_keep_random prefix, which keep this run's
// random init (how a dead head is restarted); the norm penalty enters the loss only when its weight is set.
TEST(Trainer, InitWeightsKeepRandomRestartsOnlyTheNamedTensors) {
  const std::string dir = testing::CreateTestDir();
  TrainOptions o = TinyOptions();
  o.seed = 5;
  Trainer source(o, JoinPaths(dir, "source"));
  const std::string weights = JoinPaths(dir, "source.gpw");
  source.SaveWeights(weights);
  const std::map<std::string, torch::Tensor> saved = ReadWeightFile(weights).tensors;

  o.seed = 6;  // another random init, so "kept random" differs from the file
  o.init_weights = weights;
  o.init_weights_keep_random = {"ist.regressor.inplane_predictor."};
  Trainer restarted(o, JoinPaths(dir, "restarted"));
  const std::string out = JoinPaths(dir, "restarted.gpw");
  restarted.SaveWeights(out);
  int kept = 0;
  for (const auto& [name, tensor] : ReadWeightFile(out).tensors) {
    const bool random = name.rfind("ist.regressor.inplane_predictor.", 0) == 0;
    if (random && tensor.abs().sum().item<double>() > 0) {  // zero-initialised biases are equal anyway
      EXPECT_FALSE(torch::equal(tensor, saved.at(name))) << name << " should keep the new random init";
      ++kept;
    }
    if (!random) {
      EXPECT_TRUE(torch::equal(tensor, saved.at(name))) << name << " should come from init_weights";
    }
  }
  EXPECT_GT(kept, 0);

  o.init_weights_keep_random = {"ist.no_such_module."};
  EXPECT_THROW(Trainer(o, JoinPaths(dir, "bad")), gigapose::Error);

  // The penalty term: same batch, same weights, loss grows by weight * penalty.
  o.init_weights_keep_random.clear();
  PairSampler sampler(MakeMeshSource(o), o.sampler);
  const TrainingBatch batch = CollateBatch({sampler.Sample(21), sampler.Sample(22)});
  Trainer plain(o, JoinPaths(dir, "plain"));
  o.loss.inplane_norm_weight = 2.0;
  Trainer penalised(o, JoinPaths(dir, "penalised"));
  const StepStats a = plain.Evaluate(batch), b = penalised.Evaluate(batch);
  EXPECT_GT(a.inplane_norm, 0.0);
  EXPECT_DOUBLE_EQ(a.inplane_norm, b.inplane_norm);
  EXPECT_GT(b.loss, a.loss);
  EXPECT_LE(b.loss - a.loss, 2.0 + 1e-6);  // the penalty is <= 1: tanh keeps the length in [0, sqrt 2]
}

TEST(Trainer, RotationWeightAddsTheRotatedTemplatesInfoNce) {
  TrainOptions o = TinyOptions();
  const std::string dir = testing::CreateTestDir();
  PairSampler sampler(MakeMeshSource(o), o.sampler);
  const std::vector<TrainingPair> pairs = {sampler.Sample(31), sampler.Sample(32)};
  const TrainingBatch plain_batch = CollateBatch(pairs);
  EXPECT_FALSE(plain_batch.rotated_images.defined()) << "rotated copies only when asked for";
  const TrainingBatch batch = CollateBatch(pairs, /*rotated_templates=*/true);
  ASSERT_TRUE(batch.rotated_images.defined());
  EXPECT_EQ(batch.rotated_images.sizes(), batch.template_images.sizes());
  EXPECT_GT((batch.rotated_points >= 0).all(-1).sum().item<int64_t>(), 10);
  EXPECT_TRUE(torch::equal(CollateBatch(pairs, true).rotated_images, batch.rotated_images))
      << "the angle comes from the pair's seed";

  Trainer plain(o, JoinPaths(dir, "plain"));
  o.loss.rotation_weight = 0.5;
  Trainer rotating(o, JoinPaths(dir, "rotating"));
  const StepStats a = plain.Evaluate(batch), b = rotating.Evaluate(batch);
  EXPECT_EQ(a.rotation_infonce, 0.0) << "off by default, as in the reference";
  EXPECT_GT(b.rotation_infonce, 0.0);
  EXPECT_DOUBLE_EQ(a.infonce, b.infonce);
  EXPECT_NEAR(b.loss - a.loss, 0.5 * b.rotation_infonce, 1e-4 * b.loss);
  EXPECT_THROW(rotating.Evaluate(plain_batch), gigapose::Error) << "a batch without the copies is refused";
}

TEST(Trainer, AngleRankWeightAddsTheAngleRankLoss) {
  TrainOptions o = TinyOptions();
  NetworkArchitecture arch = testing::TinyNetworkArchitecture();
  arch.ae.type = "resnet";  // the one F_ae with features on a coarser grid, as the angle search
  arch.ae.embed_dim = 48;
  arch.ae.initial_dim = 16;
  arch.ae.block_dims = {16, 24, 32, 48};
  o.architecture = ToJson(arch);
  const std::string dir = testing::CreateTestDir();
  PairSampler sampler(MakeMeshSource(o), o.sampler);
  const std::vector<TrainingPair> pairs = {sampler.Sample(33), sampler.Sample(34)};
  AngleCopies copies;
  copies.count = 3;
  copies.grid = 8;
  const TrainingBatch batch = CollateBatch(pairs, false, copies);
  Trainer plain(o, JoinPaths(dir, "plain"));
  o.loss.angle_rank_weight = 2.0;
  o.loss.angle_rank_grid = 8;
  Trainer ranking(o, JoinPaths(dir, "ranking"));
  const StepStats a = plain.Evaluate(batch), b = ranking.Evaluate(batch);
  EXPECT_EQ(a.angle_rank, 0.0) << "off by default";
  EXPECT_GT(b.angle_rank, 0.0);
  EXPECT_DOUBLE_EQ(a.infonce, b.infonce);
  EXPECT_NEAR(b.loss - a.loss, 2.0 * b.angle_rank, 1e-4 * b.loss);
  EXPECT_THROW(ranking.Evaluate(CollateBatch(pairs)), gigapose::Error) << "a batch without the copies is refused";

  // With other views (sampler.other_views): each view's hardest candidate joins the copies as a negative.
  o.sampler.other_views = 2;
  PairSampler viewing(MakeMeshSource(o), o.sampler);
  const std::vector<TrainingPair> with_views = {viewing.Sample(33), viewing.Sample(34)};
  copies.other_views = true;
  const TrainingBatch view_batch = CollateBatch(with_views, false, copies);
  Trainer other_views(o, JoinPaths(dir, "other_views"));
  const StepStats c = other_views.Evaluate(view_batch);
  EXPECT_GT(c.angle_rank, 0.0);
  EXPECT_TRUE(std::isfinite(c.loss));
  EXPECT_DOUBLE_EQ(c.infonce, b.infonce) << "the same pairs, but for their other views";
  o.loss.angle_rank_weight = 0;
  EXPECT_THROW(o.Check(), gigapose::Error) << "other views without the angle-ranking loss";
}

TEST(Trainer, OneStepChangesTheWeightsAndLowersTheLossOnAFixedBatch) {
  const TrainOptions o = TinyOptions();
  Trainer trainer(o, JoinPaths(testing::CreateTestDir(), "run"));
  PairSampler sampler(MakeMeshSource(o), o.sampler);
  const TrainingBatch batch = CollateBatch({sampler.Sample(11), sampler.Sample(12)});
  const torch::Tensor before = trainer.FlatParameters().clone();
  const StepStats s0 = trainer.Evaluate(batch);
  EXPECT_GT(s0.num_pairs, 10);
  EXPECT_GT(s0.infonce, 0);
  const StepStats step = trainer.Step(batch);
  EXPECT_NEAR(step.loss, s0.loss, 1e-4 * std::abs(s0.loss));
  EXPECT_EQ(trainer.step(), 1);
  EXPECT_FALSE(torch::equal(before, trainer.FlatParameters()));
  const StepStats s1 = trainer.Evaluate(batch);
  EXPECT_LT(s1.loss, s0.loss) << "infonce " << s0.infonce << " -> " << s1.infonce << ", scale " << s0.scale << " -> "
                              << s1.scale << ", inplane " << s0.inplane << " -> " << s1.inplane;
}

// Issue #6: a tiny model overfits a fixed set of pairs. After training on 4 fixed pairs, the reference's test-time
// matching (TemplateIndex = LocalSimilarity) retrieves each query's own template among the 4, and the nearest
// template patch of nearly every GT query patch is its GT patch; the regression losses fall too.
TEST(Trainer, TinyModelOverfitsAFixedSetOfPairs) {
  TrainOptions o = TinyOptions();
  o.lr_ae = 1e-3;
  o.lr_ist = 1e-3;
  o.loss.warmup_steps = 0;
  Trainer trainer(o, JoinPaths(testing::CreateTestDir(), "run"));
  PairSampler sampler(MakeMeshSource(o), o.sampler);
  std::vector<TrainingPair> pairs;
  for (uint64_t seed : {21, 22, 23, 24}) pairs.push_back(sampler.Sample(seed));
  const TrainingBatch batch = CollateBatch(pairs);
  const StepStats before = trainer.Evaluate(batch);
  for (int i = 0; i < 80; ++i) trainer.Step(batch);
  const StepStats after = trainer.Evaluate(batch);
  std::printf("fixed batch: infonce %.3f -> %.3f, scale %.4f -> %.4f, in-plane %.3f -> %.3f (error %.1f -> %.1f deg)\n",
              before.infonce, after.infonce, before.scale, after.scale, before.inplane, after.inplane,
              before.inplane_error_deg, after.inplane_error_deg);
  EXPECT_LT(after.infonce, 0.5 * before.infonce);
  EXPECT_LT(after.scale, before.scale);
  EXPECT_LT(after.inplane_error_deg, before.inplane_error_deg);

  torch::NoGradGuard no_grad;
  AeNetworkImpl& ae = trainer.ae();
  ae.eval();
  const torch::Tensor template_features = ae.AeFeatures(batch.template_images).contiguous();  // 4 x D x 16 x 16
  const torch::Tensor query_features = ae.AeFeatures(batch.query_images).contiguous();
  const int num = static_cast<int>(pairs.size()), dim = static_cast<int>(template_features.size(1));
  std::vector<uint8_t> template_masks;
  for (const TrainingPair& p : pairs) {
    const std::vector<uint8_t> m = PatchMaskFromImageMask(p.template_mask, 16);
    template_masks.insert(template_masks.end(), m.begin(), m.end());
  }
  const TemplateIndex index(FeatureMapsView{template_features.data_ptr<float>(), num, dim, 16}, template_masks);
  int retrieved = 0, patches = 0, patches_right = 0;
  for (int i = 0; i < num; ++i) {
    const torch::Tensor q = query_features[i].contiguous();
    const LocalSimilarityReport r =
        index.Search(FeatureMapsView{q.data_ptr<float>(), 1, dim, 16}, PatchMaskFromImageMask(pairs[i].query_mask, 16));
    retrieved += !r.candidates.empty() && r.candidates[0].template_id == i;
    // Patch level: the most similar patch of the pair's own template vs the GT patch (within one patch).
    const torch::Tensor qf = query_features[i].reshape({dim, 256}).t();      // 256 x D
    const torch::Tensor tf = template_features[i].reshape({dim, 256}).t();   // 256 x D
    const torch::Tensor best = qf.matmul(tf.t()).argmax(1);                   // 256
    const PatchCorrespondences& c = pairs[i].correspondences;
    for (const PatchMatch& m : c.matches) {
      const int b = static_cast<int>(best[m.query.index()].item<int64_t>());
      ++patches;
      patches_right += std::abs(b % 16 - m.templ.x) <= 1 && std::abs(b / 16 - m.templ.y) <= 1;
    }
  }
  std::printf("retrieval %d / %d, patch nearest neighbour within 1 patch %d / %d\n", retrieved, num, patches_right,
              patches);
  EXPECT_EQ(retrieved, num);
  EXPECT_GT(patches_right, 0.9 * patches);
}

TEST(Trainer, Bf16AutocastStepIsFiniteAndCloseToFp32) {
  TrainOptions o = TinyOptions();
  PairSampler sampler(MakeMeshSource(o), o.sampler);
  const TrainingBatch batch = CollateBatch({sampler.Sample(21), sampler.Sample(22)});
  Trainer fp32(o, JoinPaths(testing::CreateTestDir(), "fp32"));
  o.bf16 = true;
  Trainer bf16(o, JoinPaths(testing::CreateTestDir(), "bf16"));
  const StepStats a = fp32.Evaluate(batch), b = bf16.Evaluate(batch);
  EXPECT_TRUE(std::isfinite(b.loss));
  EXPECT_NEAR(b.loss, a.loss, 0.05 * std::abs(a.loss));
  EXPECT_NE(b.loss, a.loss) << "autocast had no effect";
  const StepStats step = bf16.Step(batch);
  EXPECT_TRUE(std::isfinite(step.loss));
  EXPECT_FALSE(torch::equal(fp32.FlatParameters(), bf16.FlatParameters()));
}

TEST(Trainer, ResumeGivesBitIdenticalWeights) {
  const std::string root = testing::CreateTestDir();
  TrainOptions o = TinyOptions();
  torch::Tensor straight;
  {
    Trainer a(o, JoinPaths(root, "a"));
    EXPECT_EQ(a.Run(), 4);
    straight = a.FlatParameters().clone();
  }
  EXPECT_TRUE(FileExists(JoinPaths(root, "a/weights.gpw")));
  EXPECT_TRUE(FileExists(JoinPaths(root, "a/log.csv")));
  EXPECT_TRUE(FileExists(JoinPaths(root, "a/plot.png")));  // drawn at the end of Run
  TrainOptions half = o;
  half.steps = 2;
  {
    Trainer b(half, JoinPaths(root, "b"));
    EXPECT_EQ(b.Run(), 2);
  }
  EXPECT_THROW(Trainer(half, JoinPaths(root, "b")), gigapose::Error);  // a run is there: needs resume
  TrainOptions changed = o;
  changed.lr_ist = 5e-4;
  EXPECT_THROW(Trainer(changed, JoinPaths(root, "b"), true), gigapose::Error);
  TrainOptions spread = o;  // the machine layout and the validation interval may change on resume
  spread.queue.capacity = 7;
  spread.validation.every = 3;
  Trainer resumed(spread, JoinPaths(root, "b"), /*resume=*/true);
  EXPECT_EQ(resumed.step(), 2);
  EXPECT_EQ(resumed.Run(), 2);
  EXPECT_TRUE(torch::equal(straight, resumed.FlatParameters()));
}

TEST(Trainer, SignalCheckpointsAndStops) {
  const std::string dir = JoinPaths(testing::CreateTestDir(), "run");
  Trainer trainer(TinyOptions(), dir);
  InstallTrainingSignalHandlers();
  std::raise(SIGTERM);
  EXPECT_TRUE(TrainingStopRequested());
  EXPECT_EQ(trainer.Run(), 0);
  ResetTrainingStopRequest();
  EXPECT_TRUE(FileExists(JoinPaths(dir, "checkpoints/latest")));
  EXPECT_FALSE(FileExists(JoinPaths(dir, "weights.gpw")));
  std::signal(SIGTERM, SIG_DFL);
}

}  // namespace
}  // namespace gigapose
