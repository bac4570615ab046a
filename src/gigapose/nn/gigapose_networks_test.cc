#include "gigapose/nn/gigapose_networks.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "gigapose/nn/torch_test_util.h"
#include "gigapose/nn/weight_file.h"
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

// A weight file made of the two reference fixtures' networks (tiny ViT + reduced ISTNet).
class NetworksFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string ref = gigapose::testing::SharedDir() + "/fixtures/reference/";
    vit_ = LoadTensorDict(ref + "vit_small_config.pt");
    ist_ = LoadTensorDict(ref + "ist_net.pt");
    WeightFile w;
    w.architecture.ae = AeNetArchitecture::Preset("vit_tiny");
    IstNetArchitecture& i = w.architecture.ist;
    i.initial_dim = 16, i.block_dims = {16, 24, 32, 64}, i.descriptor_size = 32, i.hidden_dim = 32;
    for (auto& item : testing::StateTensors(vit_, "ae.")) w.tensors.insert(item);
    for (auto& item : testing::StateTensors(ist_, "ist.")) w.tensors.insert(item);
    w.provenance = {{"source", "fixtures/reference"}};
    path_ = gigapose::testing::CreateTestDir() + "/fixture.gpw";
    WriteWeightFile(path_, w);
  }
  std::map<std::string, torch::Tensor> vit_, ist_;
  std::string path_;
};

TEST_F(NetworksFixture, MatchesTheOfficialNetworksThroughTheFacade) {
  const auto nets = GigaPoseNetworks::Load(path_, NetworkOptions{});
  EXPECT_EQ(nets->ae_dim(), 96);
  EXPECT_EQ(nets->ist_dim(), 32);
  EXPECT_EQ(nets->weights_hash(), HashFile(path_));
  const std::vector<float> vit_input = ToVector(vit_.at("input"));
  const Features ae = nets->AeFeatures(vit_input.data(), 2);
  EXPECT_EQ(ae.n, 2);
  EXPECT_EQ(ae.c, 96);
  EXPECT_EQ(ae.h, 16);
  EXPECT_LE(MaxAbsDiff(ae.data, ToVector(vit_.at("ae_features"))), kTolerance);

  const std::vector<float> ist_input = ToVector(ist_.at("input"));
  const Features ist = nets->IstFeatures(ist_input.data(), 2);
  EXPECT_LE(MaxAbsDiff(ist.data, ToVector(ist_.at("features"))), kTolerance);

  // Pairs b: template = input[src_img_index[b]], query = input[tar_img_index[b]].
  const torch::Tensor src_idx = ist_.at("pairs.src_img_index"), tar_idx = ist_.at("pairs.tar_img_index");
  const torch::Tensor src_pts = ist_.at("pairs.src_pts"), tar_pts = ist_.at("pairs.tar_pts");
  std::vector<PatchPair> pairs;
  for (int b = 0; b < 2; ++b) {
    for (int n = 0; n < 12; ++n) {
      PatchPair p;
      p.query_index = static_cast<int>(tar_idx[b].item<int64_t>());
      p.template_index = static_cast<int>(src_idx[b].item<int64_t>());
      p.query_x = static_cast<int>(tar_pts[b][n][0].item<int64_t>());
      p.query_y = static_cast<int>(tar_pts[b][n][1].item<int64_t>());
      p.template_x = static_cast<int>(src_pts[b][n][0].item<int64_t>());
      p.template_y = static_cast<int>(src_pts[b][n][1].item<int64_t>());
      pairs.push_back(p);
    }
  }
  const std::vector<Regression> r = nets->RegressInference(ist, ist, pairs);
  ASSERT_EQ(r.size(), 24u);
  const torch::Tensor scale = ist_.at("inference.scale"), cos_sin = ist_.at("inference.cos_sin");
  int empty = 0;
  for (int b = 0; b < 2; ++b) {
    for (int n = 0; n < 12; ++n) {
      const Regression& o = r[b * 12 + n];
      EXPECT_NEAR(o.scale, scale[b][n].item<float>(), kTolerance);
      EXPECT_NEAR(o.cos, cos_sin[b][n][0].item<float>(), kTolerance);
      EXPECT_NEAR(o.sin, cos_sin[b][n][1].item<float>(), kTolerance);
      empty += o.scale == -1000.f;
    }
  }
  EXPECT_EQ(empty, 4);
}

TEST_F(NetworksFixture, SaveThenLoadGivesIdenticalOutputs) {
  NetworkOptions options;
  options.batch_size = 1;
  const auto nets = GigaPoseNetworks::Load(path_, options);
  const std::string copy = gigapose::testing::CreateTestDir() + "/copy.gpw";
  const std::string hash = nets->Save(copy, {{"note", "re-saved"}});
  const auto again = GigaPoseNetworks::Load(copy, NetworkOptions{});
  EXPECT_EQ(again->weights_hash(), hash);
  const std::vector<float> input = ToVector(vit_.at("input"));
  // batch_size 1 (two passes) and 8 (one pass) agree.
  EXPECT_LE(MaxAbsDiff(nets->AeFeatures(input.data(), 2).data, again->AeFeatures(input.data(), 2).data), 1e-6);
  // (oneDNN may pick another convolution algorithm per batch size: equal to float rounding.)
  EXPECT_LE(MaxAbsDiff(nets->IstFeatures(input.data(), 2).data, again->IstFeatures(input.data(), 2).data), 1e-5);
}

TEST_F(NetworksFixture, RejectsBadInputsAndDevices) {
  const auto nets = GigaPoseNetworks::Load(path_, NetworkOptions{});
  EXPECT_THROW(nets->AeFeatures({cv::Mat::zeros(200, 224, CV_32FC3)}), Error);
  EXPECT_THROW(nets->IstFeatures({cv::Mat::zeros(224, 224, CV_32FC4)}), Error);
  EXPECT_THROW(nets->AeFeatures(nullptr, 1), Error);
  EXPECT_EQ(nets->AeFeatures({cv::Mat::zeros(224, 224, CV_32FC3)}).n, 1);
  const Features f = nets->IstFeatures({cv::Mat::zeros(224, 224, CV_32FC3)});
  PatchPair p;
  p.query_x = 16, p.query_y = 0, p.template_x = 0, p.template_y = 0;
  EXPECT_THROW(nets->RegressInference(f, f, {p}), Error);
  p.query_x = 0, p.template_index = 1;
  EXPECT_THROW(nets->RegressInference(f, f, {p}), Error);
  Features wrong = f;
  wrong.c = 16;
  EXPECT_THROW(nets->RegressInference(wrong, f, {}), Error);

  NetworkOptions cuda;
  cuda.device = "cuda";
  if (!torch::cuda::is_available()) {
    try {
      GigaPoseNetworks::Load(path_, cuda);
      ADD_FAILURE() << "cuda without CUDA must throw";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("CUDA is not available in this build"), std::string::npos) << e.what();
    }
  }
  NetworkOptions bad;
  bad.device = "tpu";
  EXPECT_THROW(GigaPoseNetworks::Load(path_, bad), Error);
  bad = NetworkOptions{};
  bad.batch_size = 0;
  EXPECT_THROW(GigaPoseNetworks::Load(path_, bad), Error);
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

}  // namespace
}  // namespace gigapose
