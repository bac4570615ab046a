#include "gigapose/nn/dnnl_linear.h"

#include <gtest/gtest.h>

namespace gigapose {
namespace {

// dnnl_sgemm's y = x W^T + b equals LibTorch's Linear to float rounding (relative 1e-5 of the output scale) for
// 3-D inputs with and without bias, ViT-sized and odd shapes, and an empty batch.
TEST(DnnlLinear, EqualsTorchLinearInInference) {
  torch::manual_seed(3);
  for (const bool bias : {true, false}) {
    for (const auto& shape : std::vector<std::array<int64_t, 4>>{{2, 257, 64, 192}, {1, 5, 7, 3}, {0, 4, 8, 16}}) {
      torch::nn::Linear layer(torch::nn::LinearOptions(shape[2], shape[3]).bias(bias));
      if (bias) torch::nn::init::normal_(layer->bias);
      const torch::Tensor x = torch::randn({shape[0], shape[1], shape[2]});
      c10::InferenceMode guard;
      const torch::Tensor expected = layer->forward(x);
      const torch::Tensor got = LinearForward(layer, x);
      ASSERT_EQ(got.sizes(), expected.sizes());
      if (expected.numel() == 0) continue;
      const double scale = expected.abs().max().item<double>();
      EXPECT_LE((got - expected).abs().max().item<double>(), 1e-5 * scale)
          << "bias " << bias << ", shape " << shape[0] << "x" << shape[1] << "x" << shape[2] << " -> " << shape[3];
    }
  }
}

// With autograd on (training), or when asked, it is the module's own forward: gradients flow.
TEST(DnnlLinear, FallsBackToTheModuleWhenGradientsAreNeeded) {
  torch::nn::Linear layer(torch::nn::LinearOptions(4, 3));
  const torch::Tensor x = torch::randn({2, 4}, torch::requires_grad());
  const torch::Tensor y = LinearForward(layer, x);
  y.sum().backward();
  ASSERT_TRUE(x.grad().defined());
  EXPECT_TRUE(torch::allclose(x.grad(), layer->weight.sum(0).expand({2, 4})));
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(torch::equal(LinearForward(layer, x, /*use_dnnl=*/false), layer->forward(x)));
}

// A non-float32 input (bf16 runs through oneDNN in LibTorch already) takes the module's path.
TEST(DnnlLinear, Bf16TakesTheModulePath) {
  torch::nn::Linear layer(torch::nn::LinearOptions(8, 2));
  layer->to(torch::kBFloat16);
  const torch::Tensor x = torch::randn({3, 8}).to(torch::kBFloat16);
  c10::InferenceMode guard;
  EXPECT_TRUE(torch::equal(LinearForward(layer, x), layer->forward(x)));
}

}  // namespace
}  // namespace gigapose
