#include "gigapose/nn/dnnl_linear.h"

#include <atomic>

#include <oneapi/dnnl/dnnl.h>

#include "gigapose/util/check.h"

namespace gigapose {

namespace {
std::atomic<bool> dnnl_linear_enabled{true};
}  // namespace

void SetDnnlLinearEnabled(bool enabled) { dnnl_linear_enabled = enabled; }
bool DnnlLinearEnabled() { return dnnl_linear_enabled; }

torch::Tensor LinearForward(torch::nn::Linear layer, const torch::Tensor& x, bool use_dnnl) {
  const torch::Tensor& weight = layer->weight;  // [out, in]
  const torch::Tensor& bias = layer->bias;      // [out] or undefined
  const bool inference = c10::InferenceMode::is_enabled() || !torch::GradMode::is_enabled();
  if (!use_dnnl || !dnnl_linear_enabled || !inference || !x.device().is_cpu() || x.scalar_type() != torch::kFloat32 ||
      weight.scalar_type() != torch::kFloat32 || x.dim() < 1) {
    return layer->forward(x);
  }
  const int64_t k = weight.size(1), n = weight.size(0);
  GP_CHECK(x.size(-1) == k) << "linear layer: input has " << x.size(-1) << " features, the layer expects " << k;
  const torch::Tensor a = x.reshape({-1, k}).contiguous();
  const torch::Tensor w = weight.contiguous();
  const int64_t m = a.size(0);
  std::vector<int64_t> out_shape(x.sizes().begin(), x.sizes().end());
  out_shape.back() = n;
  if (m == 0) return torch::empty(out_shape, x.options());
  // C = bias (broadcast over the rows) + A W^T, row-major: sgemm('N', 'T') with beta = 1 on the bias rows.
  torch::Tensor c = bias.defined() ? bias.reshape({1, n}).expand({m, n}).contiguous() : torch::empty({m, n}, x.options());
  const dnnl_status_t status = dnnl_sgemm('N', 'T', m, n, k, 1.f, a.data_ptr<float>(), k, w.data_ptr<float>(), k,
                                          bias.defined() ? 1.f : 0.f, c.data_ptr<float>(), n);
  GP_CHECK(status == dnnl_success) << "dnnl_sgemm(" << m << " x " << k << " x " << n << ") failed: " << status;
  return c.reshape(out_shape);
}

}  // namespace gigapose
