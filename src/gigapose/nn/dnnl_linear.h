#pragma once

// Linear layers for inference through oneDNN's sgemm (internal to the network layer; includes LibTorch).
//
// LibTorch sends float32 matrix products to the BLAS it was built with (Debian: OpenBLAS), whose kernels depend on
// its CPU detection (OPENBLAS_CORETYPE; docs/BENCHMARKS.md): on the AVX-512 machines here OpenBLAS runs its AVX2
// kernels at ~100 GFLOP/s where dnnl_sgemm reaches ~270 (bench-nets' GEMM rows). bf16 already goes to oneDNN.

#include <torch/torch.h>

namespace gigapose {

// layer(x) for x [..., in_features]. Without autograd (inference or no-grad mode), on float32 CPU tensors, as
// y = x W^T + b by dnnl_sgemm (the same values up to float rounding of the summation order); otherwise, and
// whenever `use_dnnl` is false or the process-wide switch below is off, layer->forward(x).
torch::Tensor LinearForward(torch::nn::Linear layer, const torch::Tensor& x, bool use_dnnl = true);

// The process-wide switch (default on), set by GigaPoseNetworks from NetworkOptions::dnnl_linear.
void SetDnnlLinearEnabled(bool enabled);
bool DnnlLinearEnabled();

}  // namespace gigapose
