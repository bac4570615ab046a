#include "gigapose/nn/gemm_peak.h"

#include <algorithm>
#include <thread>

#include <oneapi/dnnl/dnnl.h>
#include <torch/torch.h>

#include "gigapose/util/check.h"
#include "gigapose/util/timer.h"

namespace gigapose {

double BestGemmMs(GemmBackend backend, bool bf16, int64_t m, int64_t k, int64_t n, int products_per_pass, int passes,
                  int threads) {
  GP_CHECK(m > 0 && k > 0 && n > 0 && products_per_pass > 0 && passes > 0)
      << "BestGemmMs: bad sizes " << m << " x " << k << " x " << n << ", " << products_per_pass << " products x "
      << passes << " passes";
  GP_CHECK(!(bf16 && backend == GemmBackend::kDnnlSgemm)) << "BestGemmMs: dnnl_sgemm is float32 only";
  at::set_num_threads(threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
  torch::manual_seed(0);
  const auto type = bf16 ? torch::kBFloat16 : torch::kFloat32;
  const torch::Tensor a = torch::randn({m, k}).to(type), b = torch::randn({k, n}).to(type);
  torch::Tensor c = torch::empty({m, n});
  torch::NoGradGuard no_grad;
  auto pass = [&]() {
    for (int i = 0; i < products_per_pass; ++i) {
      if (backend == GemmBackend::kTorchMm) {
        torch::mm(a, b);
      } else {
        const dnnl_status_t status = dnnl_sgemm('N', 'N', m, n, k, 1.f, a.data_ptr<float>(), k, b.data_ptr<float>(),
                                                n, 0.f, c.data_ptr<float>(), n);
        GP_CHECK(status == dnnl_success) << "dnnl_sgemm(" << m << " x " << k << " x " << n << ") failed: " << status;
      }
    }
  };
  pass();  // warm-up: kernel creation, first touch of the output
  double best = 0;
  for (int i = 0; i < passes; ++i) {
    Timer timer;
    pass();
    const double ms = timer.ElapsedMs();
    best = i == 0 ? ms : std::min(best, ms);
  }
  return best / products_per_pass;
}

}  // namespace gigapose
