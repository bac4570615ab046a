#include "gigapose/nn/gemm_peak.h"

#include <algorithm>
#include <array>
#include <map>
#include <thread>
#include <tuple>

#include <oneapi/dnnl/dnnl.h>
#include <torch/torch.h>

#include "gigapose/util/check.h"

namespace gigapose {

void TimeGemms(GemmBackend backend, bool bf16, int64_t m, int64_t k, int64_t n, int repeats, int threads) {
  GP_CHECK(m > 0 && k > 0 && n > 0 && repeats >= 0) << "TimeGemms: bad sizes " << m << " x " << k << " x " << n
                                                    << ", repeats " << repeats;
  GP_CHECK(!(bf16 && backend == GemmBackend::kDnnlSgemm)) << "TimeGemms: dnnl_sgemm is float32 only";
  at::set_num_threads(threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
  // The operands of one shape and dtype are made once per process (the first call's cost is not the GEMM's).
  static std::map<std::tuple<bool, int64_t, int64_t, int64_t>, std::array<torch::Tensor, 3>> operands;
  std::array<torch::Tensor, 3>& abc = operands[{bf16, m, k, n}];
  if (!abc[0].defined()) {
    torch::manual_seed(0);
    const auto type = bf16 ? torch::kBFloat16 : torch::kFloat32;
    abc = {torch::randn({m, k}).to(type), torch::randn({k, n}).to(type), torch::empty({m, n})};
  }
  torch::NoGradGuard no_grad;
  for (int i = 0; i < repeats; ++i) {
    if (backend == GemmBackend::kTorchMm) {
      torch::mm(abc[0], abc[1]);
    } else {
      const dnnl_status_t status = dnnl_sgemm('N', 'N', m, n, k, 1.f, abc[0].data_ptr<float>(), k,
                                              abc[1].data_ptr<float>(), n, 0.f, abc[2].data_ptr<float>(), n);
      GP_CHECK(status == dnnl_success) << "dnnl_sgemm(" << m << " x " << k << " x " << n << ") failed: " << status;
    }
  }
}

}  // namespace gigapose
