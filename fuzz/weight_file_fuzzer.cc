// Fuzz target: the weight file reader (nn/weight_file.h ReadWeightFile) on raw file bytes (a torch zip). Most
// mutations of a zip fail its CRC checks; weight_pickle_fuzzer reaches the pickle inside a valid zip.

#include <cstddef>
#include <cstdint>

#include "fuzz_common.h"
#include "gigapose/nn/weight_file.h"
#include "weight_check.h"

using namespace gigapose;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzz::WriteInput("fuzz-input.gpw", data, size);
  fuzz::ExpectCleanError(path, [&] { fuzz::TouchTensors(ReadWeightFile(path)); });
  return 0;
}
