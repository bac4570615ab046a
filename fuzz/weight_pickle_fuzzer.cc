// Fuzz target: the weight file reader (ReadWeightFile) on the pickle inside the torch zip. The input is the
// archive's data.pkl; the target writes a valid zip around it (PyTorchStreamWriter) holding the tensor records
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
      for (const auto& [name, bytes] : fuzz::ZipRecords(path)) {
        if (name.rfind("data/", 0) != 0) continue;
        if (out[name].size() < bytes.size()) out[name] = bytes;
      }
    }
    return out;
  }();
  return records;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::vector<char> zip;
  {
    caffe2::serialize::PyTorchStreamWriter writer([&](const void* bytes, size_t n) -> size_t {
      zip.insert(zip.end(), static_cast<const char*>(bytes), static_cast<const char*>(bytes) + n);
      return n;
    });
    writer.writeRecord("data.pkl", data, size);
    for (const auto& [name, bytes] : TensorRecords()) writer.writeRecord(name, bytes.data(), bytes.size());
    writer.writeEndOfFile();
  }
  const std::string path =
      fuzz::WriteInput("fuzz-pickle.gpw", reinterpret_cast<const uint8_t*>(zip.data()), zip.size());
  fuzz::ExpectCleanError(path, [&] { fuzz::TouchTensors(ReadWeightFile(path)); });
  return 0;
}
