#pragma once

// The machine's matrix-multiply speed, for bench-nets' "fraction of peak" (torch-free header).

#include <cstdint>

namespace gigapose {

enum class GemmBackend {
  kTorchMm,    // torch::mm: fp32 through the BLAS LibTorch was built with (Debian: OpenBLAS), bf16 through oneDNN
  kDnnlSgemm,  // oneDNN's dnnl_sgemm (float32 only; the kernels are chosen from CPUID, not from OPENBLAS_CORETYPE)
};

// Milliseconds per product C[m x n] = A[m x k] B[k x n] of fixed random matrices, with `threads` intra-op
// threads (0 = all cores): the fastest of `passes` timed passes of `products_per_pass` products each, after one
// untimed pass. A peak is the best a machine does, hence the minimum. Throws gigapose::Error for bf16 with
// kDnnlSgemm or non-positive sizes.
double BestGemmMs(GemmBackend backend, bool bf16, int64_t m, int64_t k, int64_t n, int products_per_pass, int passes,
                  int threads);

}  // namespace gigapose
