// Fuzz target: the weight file reader (ReadWeightFile) on the pickle inside the torch zip. The input is the
// archive's data.pkl; the target writes a valid zip around it (testing::TorchZip) holding the tensor records
// data/<key> of the tiny weight files (tiny_weights.h; for a key both have, the larger record), so that mutations
// reach the unpickler and the format checks instead of failing a CRC (weight_file_fuzzer covers the raw bytes).

#include <cstddef>
#include <cstdint>

#include "fuzz_common.h"
#include "tiny_weights.h"
#include "weight_check.h"

using namespace gigapose;

namespace {

const std::map<std::string, std::string>& TensorRecords() {
  static const std::map<std::string, std::string> records = [] {
    std::map<std::string, std::string> out;
    for (const char* kind : {"vit", "ist"}) {
      const std::string path = fuzz::ScratchDir() + "/tiny_" + kind + ".gpw";
      WriteWeightFile(path, fuzz::TinyWeights(kind));
      for (const auto& [name, bytes] : gigapose::testing::ZipRecords(path)) {
        if (name.rfind("data/", 0) != 0) continue;
        std::string& record = out[name.substr(5)];
        if (record.size() < bytes.size()) record = bytes;
      }
    }
    return out;
  }();
  return records;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::vector<char> zip =
      gigapose::testing::TorchZip(std::string(reinterpret_cast<const char*>(data), size), TensorRecords());
  const std::string path =
      fuzz::WriteInput("fuzz-pickle.gpw", reinterpret_cast<const uint8_t*>(zip.data()), zip.size());
  fuzz::ExpectCleanError(path, [&] { fuzz::TouchTensors(ReadWeightFile(path)); });
  return 0;
}
