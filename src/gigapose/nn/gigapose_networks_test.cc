#include "gigapose/nn/gigapose_networks.h"

#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <random>

#include "gigapose/nn/torch_test_util.h"
#include "gigapose/nn/weight_file.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

using testing::LoadTensorDict;

constexpr double kTolerance = 1e-4;

std::vector<float> ToVector(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kFloat32).contiguous();
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

double MaxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) m = std::max(m, std::abs(double(a[i]) - double(b[i])));
  return m;
}

Features ToFeatures(const torch::Tensor& t) {
  Features f;
  f.n = static_cast<int>(t.size(0));
  f.c = static_cast<int>(t.size(1));
  f.h = static_cast<int>(t.size(2));
  f.w = static_cast<int>(t.size(3));
  f.data = ToVector(t);
  return f;
}

int64_t Scalar(const std::map<std::string, torch::Tensor>& f, const std::string& key) {
  return f.at(key).item<int64_t>();
}

// The architectures of the reference fixtures, from their cfg.* entries.
IstNetArchitecture IstArchitectureOf(const std::map<std::string, torch::Tensor>& f) {
  IstNetArchitecture a;
  a.input_dim = Scalar(f, "cfg.input_dim");
  a.input_size = Scalar(f, "cfg.input_size");
  a.initial_dim = Scalar(f, "cfg.initial_dim");
  a.block_dims.clear();
  const torch::Tensor dims = f.at("cfg.block_dims");
  for (int64_t i = 0; i < dims.numel(); ++i) a.block_dims.push_back(dims[i].item<int64_t>());
  a.descriptor_size = Scalar(f, "cfg.descriptor_size");
  a.hidden_dim = Scalar(f, "cfg.hidden_dim");
  a.use_tanh_act = Scalar(f, "cfg.use_tanh_act") != 0;
  a.normalize_output = Scalar(f, "cfg.normalize_output") != 0;
  a.bn_eps = f.at("cfg.bn_eps").item<double>();
  EXPECT_EQ(Scalar(f, "cfg.n_heads"), 0);
  return a;
}

AeNetArchitecture AeArchitectureOf(const std::map<std::string, torch::Tensor>& f) {
  AeNetArchitecture a;
  a.img_size = Scalar(f, "cfg.img_size");
  a.patch_size = Scalar(f, "cfg.patch_size");
  a.embed_dim = Scalar(f, "cfg.embed_dim");
  a.depth = Scalar(f, "cfg.depth");
  a.num_heads = Scalar(f, "cfg.num_heads");
  a.ffn_hidden = Scalar(f, "cfg.ffn_hidden");
  a.layerscale = f.at("cfg.init_values").item<double>() > 0;
  a.layernorm_eps = f.at("cfg.layernorm_eps").item<double>();
  a.interpolate_offset = f.at("cfg.interpolate_offset").item<double>();
  a.num_register_tokens = Scalar(f, "cfg.num_register_tokens");
  a.qkv_bias = Scalar(f, "cfg.qkv_bias") != 0;
  return a;
}

// An F_ist-only weight file made of the ISTNet reference fixture, on the in-repository subset
// (testdata/reference/ist_net_subset.pt) and, when ../shared holds it, the full official file.
class IstNetworksFixture : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    const std::string path = gigapose::testing::FixturePath(GetParam(), "reference/ist_net_subset.pt", kShared);
    if (path.empty()) GTEST_SKIP() << gigapose::testing::MissingSharedMessage(kShared);
    ist_ = LoadTensorDict(path);
    WeightFile w;
    w.architecture.has_ae = false;
    w.architecture.ist = IstArchitectureOf(ist_);
    for (auto& item : testing::StateTensors(ist_, "ist.")) w.tensors.insert(item);
    w.provenance = {{"source", path}};
    path_ = gigapose::testing::CreateTestDir() + "/fixture.gpw";
    WriteWeightFile(path_, w);
  }
  static constexpr const char* kShared = "fixtures/reference/ist_net.pt";
  std::map<std::string, torch::Tensor> ist_;
  std::string path_;
};

TEST_P(IstNetworksFixture, MatchesTheOfficialIstNetThroughTheFacade) {
  const auto nets = GigaPoseNetworks::Load(path_, NetworkOptions{});
  EXPECT_FALSE(nets->has_ae());
  EXPECT_EQ(nets->ist_dim(), ist_.at("features").size(1));
  EXPECT_EQ(nets->weights_hash(), HashFile(path_));
  // features[i] is the backbone output of input[i] (the subset holds the input of image 0 only).
  const torch::Tensor input = ist_.at("input");
  const int n = static_cast<int>(input.size(0));
  const std::vector<float> ist_input = ToVector(input);
  const Features ist = nets->IstFeatures(ist_input.data(), n);
  EXPECT_EQ(ist.n, n);
  EXPECT_EQ(ist.c, ist_.at("features").size(1));
  EXPECT_EQ(ist.h, ist_.at("features").size(2));
  EXPECT_EQ(ist.w, ist_.at("features").size(3));
  EXPECT_LE(MaxAbsDiff(ist.data, ToVector(ist_.at("features").slice(0, 0, n))), kTolerance);

  // Pairs b: template = features[src_img_index[b]], query = features[tar_img_index[b]]; every non-empty slot of every
  // row (the official empty slots, (-1, -1), are not correspondences: their outputs are the -1000 fill).
  const Features maps = ToFeatures(ist_.at("features"));
  const torch::Tensor src_idx = ist_.at("pairs.src_img_index"), tar_idx = ist_.at("pairs.tar_img_index");
  const torch::Tensor src_pts = ist_.at("pairs.src_pts"), tar_pts = ist_.at("pairs.tar_pts");
  const int64_t rows = src_pts.size(0), slots = src_pts.size(1);
  const torch::Tensor scale = ist_.at("inference.scale"), cos_sin = ist_.at("inference.cos_sin");
  int empty = 0, checked = 0;
  for (int64_t b = 0; b < rows; ++b) {
    std::vector<PatchMatch> matches;
    std::vector<int64_t> slot_of;
    for (int64_t s = 0; s < slots; ++s) {
      PatchMatch m;
      m.query = {static_cast<int>(tar_pts[b][s][0].item<int64_t>()), static_cast<int>(tar_pts[b][s][1].item<int64_t>())};
      m.templ = {static_cast<int>(src_pts[b][s][0].item<int64_t>()), static_cast<int>(src_pts[b][s][1].item<int64_t>())};
      if (std::min({m.query.x, m.query.y, m.templ.x, m.templ.y}) < 0) {
        ++empty;
        EXPECT_EQ(scale[b][s].item<float>(), -1000.f) << "an empty official slot holds the fill value";
        continue;
      }
      matches.push_back(m);
      slot_of.push_back(s);
    }
    nets->RegressInference(maps, static_cast<int>(tar_idx[b].item<int64_t>()), maps,
                           static_cast<int>(src_idx[b].item<int64_t>()), &matches);
    for (size_t i = 0; i < matches.size(); ++i) {
      const int64_t s = slot_of[i];
      EXPECT_NEAR(matches[i].scale, scale[b][s].item<float>(), kTolerance);
      EXPECT_NEAR(matches[i].cos, cos_sin[b][s][0].item<float>(), kTolerance);
      EXPECT_NEAR(matches[i].sin, cos_sin[b][s][1].item<float>(), kTolerance);
      ++checked;
    }
  }
  EXPECT_EQ(checked + empty, rows * slots);
  EXPECT_GT(checked, 0);
}

TEST_P(IstNetworksFixture, SaveThenLoadGivesIdenticalOutputs) {
  NetworkOptions options;
  options.batch_size = 1;
  const auto nets = GigaPoseNetworks::Load(path_, options);
  const std::string copy = gigapose::testing::CreateTestDir() + "/copy.gpw";
  const std::string hash = nets->Save(copy, {{"note", "re-saved"}});
  const auto again = GigaPoseNetworks::Load(copy, NetworkOptions{});
  EXPECT_EQ(again->weights_hash(), hash);
  // The fixture's images and their mirror images: batch_size 1 (one pass per image) and 8 (one pass) agree.
  const torch::Tensor images = torch::cat({ist_.at("input"), ist_.at("input").flip(-1)});
  const int n = static_cast<int>(images.size(0));
  const std::vector<float> input = ToVector(images);
  // (oneDNN may pick another convolution algorithm per batch size: equal to float rounding.)
  EXPECT_LE(MaxAbsDiff(nets->IstFeatures(input.data(), n).data, again->IstFeatures(input.data(), n).data), 1e-5);
}

INSTANTIATE_TEST_SUITE_P(Fixtures, IstNetworksFixture, ::testing::ValuesIn(gigapose::testing::FixtureSources()),
                         [](const auto& info) { return info.param; });

// An F_ae-only weight file made of the DINOv2 reference fixture. That fixture (5 MB, 2.1 MB of weights) is not in
// the repository (testdata/README.md): these tests need ../shared.
class VitNetworksFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    GIGAPOSE_SKIP_WITHOUT_SHARED(kShared);
    vit_ = LoadTensorDict(gigapose::testing::SharedPath(kShared));
    WeightFile w;
    w.architecture.has_ist = false;
    w.architecture.ae = AeArchitectureOf(vit_);
    for (auto& item : testing::StateTensors(vit_, "ae.")) w.tensors.insert(item);
    w.provenance = {{"source", kShared}};
    path_ = gigapose::testing::CreateTestDir() + "/fixture.gpw";
    WriteWeightFile(path_, w);
  }
  static constexpr const char* kShared = "fixtures/reference/vit_small_config.pt";
  std::map<std::string, torch::Tensor> vit_;
  std::string path_;
};

TEST_F(VitNetworksFixture, MatchesTheOfficialDinoV2ThroughTheFacade) {
  const auto nets = GigaPoseNetworks::Load(path_, NetworkOptions{});
  EXPECT_FALSE(nets->has_ist());
  const torch::Tensor expected = vit_.at("ae_features");
  EXPECT_EQ(nets->ae_dim(), expected.size(1));
  EXPECT_EQ(nets->weights_hash(), HashFile(path_));
  const torch::Tensor input = vit_.at("input");
  const int n = static_cast<int>(input.size(0));
  const std::vector<float> vit_input = ToVector(input);
  const Features ae = nets->AeFeatures(vit_input.data(), n);
  EXPECT_EQ(ae.n, n);
  EXPECT_EQ(ae.c, expected.size(1));
  EXPECT_EQ(ae.h, expected.size(2));
  EXPECT_EQ(ae.w, expected.size(3));
  EXPECT_LE(MaxAbsDiff(ae.data, ToVector(expected)), kTolerance);
}

TEST_F(VitNetworksFixture, SaveThenLoadGivesIdenticalOutputs) {
  NetworkOptions options;
  options.batch_size = 1;
  const auto nets = GigaPoseNetworks::Load(path_, options);
  const std::string copy = gigapose::testing::CreateTestDir() + "/copy.gpw";
  const std::string hash = nets->Save(copy, {{"note", "re-saved"}});
  const auto again = GigaPoseNetworks::Load(copy, NetworkOptions{});
  EXPECT_EQ(again->weights_hash(), hash);
  const torch::Tensor images = vit_.at("input");
  const int n = static_cast<int>(images.size(0));
  const std::vector<float> input = ToVector(images);
  // batch_size 1 (one pass per image) and 8 (one pass) agree.
  EXPECT_LE(MaxAbsDiff(nets->AeFeatures(input.data(), n).data, again->AeFeatures(input.data(), n).data), 1e-6);
}

// Input and option checks of the facade, on random weights (no fixture needed).
TEST(GigaPoseNetworks, RejectsBadInputsAndDevices) {
  NetworkArchitecture a;
  a.ae = AeNetArchitecture::Preset("vit_tiny");
  a.ist.initial_dim = 8, a.ist.block_dims = {8, 8, 16, 16}, a.ist.descriptor_size = 8, a.ist.hidden_dim = 8;
  const std::string path = gigapose::testing::CreateTestDir() + "/random.gpw";
  GigaPoseNetworks::CreateRandom(a, NetworkOptions{}, 3)->Save(path, nlohmann::json{{"source", "test"}});
  const auto nets = GigaPoseNetworks::Load(path, NetworkOptions{});
  EXPECT_THROW(nets->AeFeatures({cv::Mat::zeros(200, 224, CV_32FC3)}), Error);
  EXPECT_THROW(nets->IstFeatures({cv::Mat::zeros(224, 224, CV_32FC4)}), Error);
  EXPECT_THROW(nets->AeFeatures(nullptr, 1), Error);
  EXPECT_EQ(nets->AeFeatures({cv::Mat::zeros(224, 224, CV_32FC3)}).n, 1);
  const Features f = nets->IstFeatures({cv::Mat::zeros(224, 224, CV_32FC3)});
  std::vector<PatchMatch> outside(1);
  outside[0].query = {16, 0};
  EXPECT_THROW(nets->RegressInference(f, 0, f, 0, &outside), Error);
  std::vector<PatchMatch> inside(1);
  EXPECT_THROW(nets->RegressInference(f, 0, f, 1, &inside), Error) << "template map 1 of 1";
  Features wrong = f;
  wrong.c = 16;
  std::vector<PatchMatch> none;
  EXPECT_THROW(nets->RegressInference(wrong, 0, f, 0, &none), Error);

  NetworkOptions cuda;
  cuda.device = "cuda";
  if (!torch::cuda::is_available()) {
    try {
      GigaPoseNetworks::Load(path, cuda);
      ADD_FAILURE() << "cuda without CUDA must throw";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("CUDA is not available in this build"), std::string::npos) << e.what();
    }
  }
  NetworkOptions bad;
  bad.device = "tpu";
  EXPECT_THROW(GigaPoseNetworks::Load(path, bad), Error);
  bad = NetworkOptions{};
  bad.batch_size = 0;
  EXPECT_THROW(GigaPoseNetworks::Load(path, bad), Error);
}

// RegressInferenceBatch stacks the rows of several map pairs in one forward pass: each job gets what
// RegressInference gives it alone (fp32, random weights; 1e-5: another batch size may block the GEMMs differently).
TEST(GigaPoseNetworks, RegressInferenceBatchGivesEachJobItsOwnPredictions) {
  NetworkArchitecture a;
  a.has_ae = false;
  a.ist.initial_dim = 8, a.ist.block_dims = {8, 8, 16, 16}, a.ist.descriptor_size = 8, a.ist.hidden_dim = 8;
  const auto nets = GigaPoseNetworks::CreateRandom(a, NetworkOptions{}, 5);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<cv::Mat> images;
  for (int i = 0; i < 3; ++i) {
    cv::Mat image(224, 224, CV_32FC3);
    for (auto it = image.begin<cv::Vec3f>(); it != image.end<cv::Vec3f>(); ++it) *it = {u(rng), u(rng), u(rng)};
    images.push_back(image);
  }
  const Features f = nets->IstFeatures(images);
  std::uniform_int_distribution<int> cell(0, 15);
  const auto random_matches = [&](int count) {
    std::vector<PatchMatch> matches(count);
    for (PatchMatch& m : matches) m.query = {cell(rng), cell(rng)}, m.templ = {cell(rng), cell(rng)};
    return matches;
  };
  // Jobs (query map, template map): (0, 1) with 7 matches, (2, 0) with none, (1, 2) with 12.
  const std::vector<std::pair<int, int>> pairs = {{0, 1}, {2, 0}, {1, 2}};
  std::vector<std::vector<PatchMatch>> alone = {random_matches(7), {}, random_matches(12)};
  std::vector<std::vector<PatchMatch>> batched = alone;
  std::vector<RegressionMaps> jobs;
  for (size_t j = 0; j < pairs.size(); ++j) {
    nets->RegressInference(f, pairs[j].first, f, pairs[j].second, &alone[j]);
    jobs.push_back(RegressionMaps{f.map(pairs[j].first), f.map(pairs[j].second), 16, 16, &batched[j]});
  }
  nets->RegressInferenceBatch(jobs);
  for (size_t j = 0; j < pairs.size(); ++j) {
    ASSERT_EQ(batched[j].size(), alone[j].size());
    for (size_t i = 0; i < alone[j].size(); ++i) {
      EXPECT_NEAR(batched[j][i].scale, alone[j][i].scale, 1e-5) << "job " << j << " match " << i;
      EXPECT_NEAR(batched[j][i].cos, alone[j][i].cos, 1e-5) << "job " << j << " match " << i;
      EXPECT_NEAR(batched[j][i].sin, alone[j][i].sin, 1e-5) << "job " << j << " match " << i;
    }
  }
  EXPECT_NE(alone[0][0].scale, alone[2][0].scale) << "the jobs' predictions should differ (different maps)";
  std::vector<PatchMatch> outside(1);
  outside[0].templ = {0, 16};
  EXPECT_THROW(nets->RegressInferenceBatch({RegressionMaps{f.map(0), f.map(1), 16, 16, &outside}}), Error);
}

// fp32 vs bf16 agreement of random-init ViT-S/14 patch features on two N(0, 1) images.
TEST(GigaPoseNetworks, Bf16AgreesWithFp32OnVitS) {
  NetworkArchitecture a;
  a.ae = AeNetArchitecture::Preset("vit_s");
  a.has_ist = false;
  NetworkOptions fp32, bf16;
  bf16.bf16 = true;
  const auto n32 = GigaPoseNetworks::CreateRandom(a, fp32, 7);
  const auto n16 = GigaPoseNetworks::CreateRandom(a, bf16, 7);
  std::mt19937 rng(11);
  std::normal_distribution<float> normal;
  std::vector<float> images(2 * 3 * 224 * 224);
  for (float& v : images) v = normal(rng);
  const Features f32 = n32->AeFeatures(images.data(), 2), f16 = n16->AeFeatures(images.data(), 2);
  const int c = f32.c, hw = 256;
  auto dot = [&](const Features& x, int i, int p, const Features& y, int j, int q) {
    double s = 0;
    for (int k = 0; k < c; ++k) s += double(x.map(i)[k * hw + p]) * y.map(j)[k * hw + q];
    return s;
  };
  double sum = 0, min_cos = 1;
  for (int i = 0; i < 2; ++i) {
    for (int p = 0; p < hw; ++p) {
      const double cs = dot(f32, i, p, f16, i, p);
      sum += cs, min_cos = std::min(min_cos, cs);
    }
  }
  auto nearest = [&](const Features& f, int p) {
    int best = 0;
    double best_sim = -2;
    for (int q = 0; q < hw; ++q) {
      const double s = dot(f, 0, p, f, 1, q);
      if (s > best_sim) best_sim = s, best = q;
    }
    return best;
  };
  int agree = 0;
  for (int p = 0; p < hw; ++p) agree += nearest(f32, p) == nearest(f16, p);
  const double mean_cos = sum / (2 * hw), agreement = double(agree) / hw;
  std::printf("ViT-S/14 random init, fp32 vs bf16: mean cosine %.6f, min cosine %.6f, nearest-patch agreement %.1f%%\n",
              mean_cos, min_cos, 100 * agreement);
  ::testing::Test::RecordProperty("mean_cosine", std::to_string(mean_cos));
  ::testing::Test::RecordProperty("nearest_patch_agreement", std::to_string(agreement));
  EXPECT_GT(mean_cos, 0.999);
  EXPECT_GT(min_cos, 0.99);
  EXPECT_GT(agreement, 0.8);
}

// NetworkOptions::channels_last (the default) runs the same network as PyTorch's NCHW layout: the shipped model's
// F_ae and F_ist on four images of uniform [0, 1] values, in fp32 and in bf16. Tolerances fixed before measuring: fp32 max |difference| <= 1e-4
// (float rounding of another summation order; the features are L2-normalised F_ae / tanh-bounded F_ist values);
// bf16 per-patch cosine >= 0.999 on average and >= 0.99 everywhere (bf16 rounds every layer's activations, so a
// different summation order moves the result by bf16 steps). Measured figures are printed.
TEST(GigaPoseNetworks, ChannelsLastGivesTheNchwFeaturesOfTheShippedModel) {
  const std::string weights = JoinPaths(testing::SourceDir(), "models/gigapose-lite.gpw");
  ASSERT_TRUE(FileExists(weights)) << weights;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  const int n = 4;
  std::vector<float> images(static_cast<size_t>(n) * 3 * 224 * 224);
  for (float& v : images) v = uniform(rng);
  for (const bool bf16 : {false, true}) {
    NetworkOptions nchw, nhwc;
    nchw.bf16 = nhwc.bf16 = bf16;
    nchw.force_fp32 = nhwc.force_fp32 = !bf16;
    nchw.channels_last = false;
    nhwc.channels_last = true;
    const auto a = GigaPoseNetworks::Load(weights, nchw);
    const auto b = GigaPoseNetworks::Load(weights, nhwc);
    const std::pair<Features, Features> pairs[2] = {{a->AeFeatures(images.data(), n), b->AeFeatures(images.data(), n)},
                                                    {a->IstFeatures(images.data(), n), b->IstFeatures(images.data(), n)}};
    const char* names[2] = {"F_ae", "F_ist"};
    for (int k = 0; k < 2; ++k) {
      const Features& x = pairs[k].first;
      const Features& y = pairs[k].second;
      ASSERT_EQ(x.data.size(), y.data.size());
      double sum_cos = 0, min_cos = 1;
      const int hw = x.h * x.w;
      for (int i = 0; i < n; ++i) {
        for (int p = 0; p < hw; ++p) {
          double xy = 0, xx = 0, yy = 0;
          for (int c = 0; c < x.c; ++c) {
            const double u = x.map(i)[c * hw + p], v = y.map(i)[c * hw + p];
            xy += u * v, xx += u * u, yy += v * v;
          }
          const double cs = xx > 0 && yy > 0 ? xy / std::sqrt(xx * yy) : 1.0;
          sum_cos += cs, min_cos = std::min(min_cos, cs);
        }
      }
      const double max_diff = MaxAbsDiff(x.data, y.data), mean_cos = sum_cos / (n * hw);
      std::printf("%s %s, NCHW vs channels-last: max |diff| %.3g, mean cosine %.7f, min cosine %.7f\n", names[k],
                  bf16 ? "bf16" : "fp32", max_diff, mean_cos, min_cos);
      if (bf16) {
        EXPECT_GE(mean_cos, 0.999) << names[k];
        EXPECT_GE(min_cos, 0.99) << names[k];
      } else {
        EXPECT_LE(max_diff, 1e-4) << names[k];
      }
    }
  }
}

// NetworkOptions::inter_op (the default) splits a call's images over single-threaded workers and runs
// RunConcurrently's calls side by side. The shipped model's F_ae (on the 16 x 16 and the angle search's 12 x 12
// grid), F_ist and heads give, in fp32 and bf16, the features of one forward over all images on two intra-op
// threads, up to float rounding. Measured here (AMD EPYC, AVX512-BF16): bf16 bitwise equal; fp32 within
// 1.2e-6 (F_ist, whose values are unnormalised) once the batch differs, as oneDNN blocks its GEMMs by batch.
// Tolerances: 1e-5 for fp32, 1e-2 for bf16 (one bf16 rounding step, for CPUs whose kernels block otherwise);
// the test prints the measured differences.
TEST(GigaPoseNetworks, InterOpGivesTheFeaturesOfOneForward) {
  const std::string weights = JoinPaths(testing::SourceDir(), "models/gigapose-lite.gpw");
  ASSERT_TRUE(FileExists(weights)) << weights;
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  const int n = 3;
  std::vector<float> images(static_cast<size_t>(n) * 3 * 224 * 224);
  for (float& v : images) v = uniform(rng);
  for (const bool bf16 : {false, true}) {
    NetworkOptions serial, inter;
    serial.bf16 = inter.bf16 = bf16;
    serial.force_fp32 = inter.force_fp32 = !bf16;
    serial.num_threads = inter.num_threads = 2;
    serial.inter_op = false;
    const auto a = GigaPoseNetworks::Load(weights, serial);
    const auto b = GigaPoseNetworks::Load(weights, inter);
    EXPECT_EQ(a->inter_op_workers(), 0);
    EXPECT_EQ(b->inter_op_workers(), 2);
    const double tolerance = bf16 ? 1e-2 : 1e-5;
    for (int count : {1, 2, 3}) {
      const double ae = MaxAbsDiff(a->AeFeatures(images.data(), count).data, b->AeFeatures(images.data(), count).data);
      const double grid = MaxAbsDiff(a->AeFeaturesOnGrid(images.data(), count, 12).data,
                                     b->AeFeaturesOnGrid(images.data(), count, 12).data);
      const double ist = MaxAbsDiff(a->IstFeatures(images.data(), count).data, b->IstFeatures(images.data(), count).data);
      std::printf("%s, %d images: max |diff| F_ae %.3g, F_ae 12 x 12 %.3g, F_ist %.3g\n", bf16 ? "bf16" : "fp32", count,
                  ae, grid, ist);
      EXPECT_LE(ae, tolerance);
      EXPECT_LE(grid, tolerance);
      EXPECT_LE(ist, tolerance);
    }
    // Two calls side by side (and the heads inside a task) give what they give one after the other.
    const Features ist = a->IstFeatures(images.data(), 2);
    std::vector<PatchMatch> expected(5), side(5);
    for (int i = 0; i < 5; ++i) expected[i].query = expected[i].templ = PatchCell{i, 2 * i};
    side = expected;
    a->RegressInference(ist, 0, ist, 1, &expected);
    Features ae_side, grid_side;
    b->RunConcurrently({[&] { ae_side = b->AeFeatures(images.data(), 2); },
                        [&] {
                          grid_side = b->AeFeaturesOnGrid(images.data() + 3 * 224 * 224, 2, 12);
                          b->RegressInference(ist, 0, ist, 1, &side);
                        }});
    EXPECT_LE(MaxAbsDiff(ae_side.data, a->AeFeatures(images.data(), 2).data), tolerance);
    EXPECT_LE(MaxAbsDiff(grid_side.data, a->AeFeaturesOnGrid(images.data() + 3 * 224 * 224, 2, 12).data), tolerance);
    for (int i = 0; i < 5; ++i) {
      EXPECT_NEAR(side[i].scale, expected[i].scale, tolerance);
      EXPECT_NEAR(side[i].cos, expected[i].cos, tolerance);
      EXPECT_NEAR(side[i].sin, expected[i].sin, tolerance);
    }
  }
  // Without a second thread there are no workers, and RunConcurrently runs the tasks in order (network calls
  // among them).
  NetworkOptions one;
  one.num_threads = 1;
  const auto c = GigaPoseNetworks::Load(weights, one);
  EXPECT_EQ(c->inter_op_workers(), 0);
  std::vector<int> order;
  c->RunConcurrently({[&] { order.push_back(1); },
                      [&] {
                        EXPECT_EQ(c->AeFeatures(images.data(), 1).n, 1);
                        order.push_back(2);
                      }});
  EXPECT_EQ(order, (std::vector<int>{1, 2}));
}

TEST(GigaPoseNetworks, CreateRandomIsDeterministicPerSeed) {
  NetworkArchitecture a;
  a.ae = AeNetArchitecture::Preset("vit_tiny");
  a.ist.initial_dim = 8, a.ist.block_dims = {8, 8, 16, 16}, a.ist.descriptor_size = 8, a.ist.hidden_dim = 8;
  const std::vector<float> image(3 * 224 * 224, 0.5f);
  const auto x = GigaPoseNetworks::CreateRandom(a, NetworkOptions{}, 1);
  const auto y = GigaPoseNetworks::CreateRandom(a, NetworkOptions{}, 1);
  const auto z = GigaPoseNetworks::CreateRandom(a, NetworkOptions{}, 2);
  EXPECT_EQ(x->AeFeatures(image.data(), 1).data, y->AeFeatures(image.data(), 1).data);
  EXPECT_NE(x->AeFeatures(image.data(), 1).data, z->AeFeatures(image.data(), 1).data);
  EXPECT_EQ(x->IstFeatures(image.data(), 1).c, 8);
  EXPECT_NE(x->Description().find("D=96"), std::string::npos) << x->Description();
}

TEST(GigaPoseNetworks, LoadFollowsTheFilesPrecisionRecommendationUnlessForcedToFp32) {
  NetworkArchitecture a;
  a.ae = AeNetArchitecture::Preset("vit_tiny");
  a.ist.initial_dim = 8, a.ist.block_dims = {8, 8, 16, 16}, a.ist.descriptor_size = 8, a.ist.hidden_dim = 8;
  const std::string dir = testing::CreateTestDir();
  const std::string plain = dir + "/plain.gpw", recommended = dir + "/bf16.gpw";
  const auto nets = GigaPoseNetworks::CreateRandom(a, NetworkOptions{}, 1);
  nets->Save(plain, nlohmann::json{{"source", "test"}});
  nets->Save(recommended, nlohmann::json{{"source", "test"}, {"inference_dtype", "bf16"}});
  auto ends_with = [](const std::string& text, const std::string& dtype) {
    return text.find(" " + dtype + ",") != std::string::npos;
  };
  EXPECT_TRUE(ends_with(GigaPoseNetworks::Load(plain, NetworkOptions{})->Description(), "fp32"));
  EXPECT_TRUE(ends_with(GigaPoseNetworks::Load(recommended, NetworkOptions{})->Description(), "bf16"));
  NetworkOptions forced;
  forced.force_fp32 = true;
  EXPECT_TRUE(ends_with(GigaPoseNetworks::Load(recommended, forced)->Description(), "fp32"));
  forced.bf16 = true;  // contradictory
  EXPECT_THROW(forced.Check(), gigapose::Error);
}

// The recommendations a weight file may record (query_rotations, canonical_inplane, coarse_improvements,
// angle_search): read when present, the reference's behaviour (1 crop, no second pass, no improvement, no angle
// search) when absent, and a bad value refused naming the file and it.
TEST(GigaPoseNetworks, LoadReadsTheFilesInplaneRecommendationsAndRefusesBadOnes) {
  NetworkArchitecture a;
  a.ae = AeNetArchitecture::Preset("vit_tiny");
  a.ist.initial_dim = 8, a.ist.block_dims = {8, 8, 16, 16}, a.ist.descriptor_size = 8, a.ist.hidden_dim = 8;
  const std::string dir = testing::CreateTestDir();
  const auto nets = GigaPoseNetworks::CreateRandom(a, NetworkOptions{}, 1);
  const std::string plain = dir + "/plain.gpw", recommended = dir + "/inplane.gpw";
  nets->Save(plain, nlohmann::json{{"source", "test"}});
  nets->Save(recommended, nlohmann::json{{"source", "test"}, {"query_rotations", 4}, {"canonical_inplane", true},
                                         {"coarse_improvements", true}, {"angle_search", 16}});
  const auto without = GigaPoseNetworks::Load(plain, NetworkOptions{});
  EXPECT_EQ(without->recommended_query_rotations(), 1);
  EXPECT_EQ(without->recommended_canonical_inplane(), 0);
  EXPECT_FALSE(without->recommended_coarse_improvements());
  EXPECT_EQ(without->recommended_angle_search(), 0);
  const auto with = GigaPoseNetworks::Load(recommended, NetworkOptions{});
  EXPECT_EQ(with->recommended_query_rotations(), 4);
  EXPECT_EQ(with->recommended_canonical_inplane(), 1);  // true = one canonical crop
  EXPECT_TRUE(with->recommended_coarse_improvements());
  EXPECT_EQ(with->recommended_angle_search(), 16);
  const std::string two = dir + "/two_canonical.gpw";
  nets->Save(two, nlohmann::json{{"source", "test"}, {"canonical_inplane", 2}});
  EXPECT_EQ(GigaPoseNetworks::Load(two, NetworkOptions{})->recommended_canonical_inplane(), 2);
  // Each bad value is refused with a message that names the file and contains `fragment`.
  const auto expect_refused = [&](const std::string& name, const nlohmann::json& provenance,
                                  const std::string& fragment) {
    const std::string path = dir + "/" + name + ".gpw";
    nets->Save(path, provenance);
    try {
      GigaPoseNetworks::Load(path, NetworkOptions{});
      ADD_FAILURE() << name << " was accepted";
    } catch (const gigapose::Error& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_refused("bad_canonical", {{"source", "test"}, {"canonical_inplane", "yes"}},
                 "canonical_inplane must be true, false or a number of canonical crops in [0, 16], got \"yes\"");
  expect_refused("bad_coarse", {{"source", "test"}, {"coarse_improvements", 1}},
                 "coarse_improvements must be true or false, got 1");
  expect_refused("bad_rotations", {{"source", "test"}, {"query_rotations", 0}},
                 "query_rotations must be an integer in [1, 64], got 0");
  expect_refused("bad_angle_search", {{"source", "test"}, {"angle_search", 1}},
                 "angle_search must be 0 or an integer in [2, 64], got 1");
}

}  // namespace
}  // namespace gigapose
