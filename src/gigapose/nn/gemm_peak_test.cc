#include "gigapose/nn/gemm_peak.h"

#include <gtest/gtest.h>

#include "gigapose/util/check.h"

namespace gigapose {
namespace {

TEST(GemmPeak, RunsEachBackendAndRejectsBadRequests) {
  EXPECT_NO_THROW(TimeGemms(GemmBackend::kTorchMm, false, 64, 32, 48, 2, 1));
  EXPECT_NO_THROW(TimeGemms(GemmBackend::kTorchMm, true, 64, 32, 48, 2, 1));
  EXPECT_NO_THROW(TimeGemms(GemmBackend::kDnnlSgemm, false, 64, 32, 48, 2, 1));
  EXPECT_THROW(TimeGemms(GemmBackend::kDnnlSgemm, true, 64, 32, 48, 1, 1), Error);  // no bf16 sgemm
  EXPECT_THROW(TimeGemms(GemmBackend::kTorchMm, false, 0, 32, 48, 1, 1), Error);
}

}  // namespace
}  // namespace gigapose
