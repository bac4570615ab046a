#include "gigapose/nn/gemm_peak.h"

#include <gtest/gtest.h>

#include "gigapose/util/check.h"

namespace gigapose {
namespace {

TEST(GemmPeak, RunsEachBackendAndRejectsBadRequests) {
  EXPECT_GT(BestGemmMs(GemmBackend::kTorchMm, false, 64, 32, 48, 2, 2, 1), 0.0);
  EXPECT_GT(BestGemmMs(GemmBackend::kTorchMm, true, 64, 32, 48, 2, 2, 1), 0.0);
  EXPECT_GT(BestGemmMs(GemmBackend::kDnnlSgemm, false, 64, 32, 48, 2, 2, 1), 0.0);
  EXPECT_THROW(BestGemmMs(GemmBackend::kDnnlSgemm, true, 64, 32, 48, 1, 1, 1), Error);  // no bf16 sgemm
  EXPECT_THROW(BestGemmMs(GemmBackend::kTorchMm, false, 0, 32, 48, 1, 1, 1), Error);
  EXPECT_THROW(BestGemmMs(GemmBackend::kTorchMm, false, 64, 32, 48, 1, 0, 1), Error);
}

}  // namespace
}  // namespace gigapose
