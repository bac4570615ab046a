// Fuzz target: the BOP results CSV reader (bop/results_csv.h ParseBopResults, what ReadBopResults runs on the
// file's text). A returned estimate has a finite score, R, t and time and R within the rotation tolerance.

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "fuzz_common.h"
#include "gigapose/bop/results_csv.h"

using namespace gigapose;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string name = "fuzz-results.csv";
  const std::string text(reinterpret_cast<const char*>(data), size);
  fuzz::ExpectCleanError(name, [&] {
    const BopResults results = ParseBopResults(text, name);
    for (const BopEstimate& e : results.estimates) {
      if (!std::isfinite(e.score) || !e.R.allFinite() || !e.t.allFinite() || !std::isfinite(e.time)) {
        fuzz::Fail("line " + std::to_string(e.line) + ": a non-finite value was accepted");
      }
      if (!(e.R.determinant() > 0)) fuzz::Fail("line " + std::to_string(e.line) + ": det R <= 0 was accepted");
    }
  });
  return 0;
}
