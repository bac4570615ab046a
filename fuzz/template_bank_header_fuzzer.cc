// Fuzz target: the template bank reader (TemplateBank::Load) on its JSON header. The input is the header text;
// the target lays it out as a bank file (magic, the header's true length, the header, padding) followed by the
// blob area of the tiny bank of tiny_inputs.h, so that mutations reach the field parsing instead of failing at
// the length check (template_bank_fuzzer covers the raw bytes).

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "bank_check.h"
#include "fuzz_common.h"
#include "tiny_inputs.h"

using namespace gigapose;

namespace {

const std::vector<char>& Blobs() {
  static const std::vector<char> blobs = [] {
    const std::string path = fuzz::ScratchDir() + "/tiny.bank";
    fuzz::TinyBank().Save(path, /*half_features=*/false);
    std::string header;
    std::vector<char> area;
    fuzz::SplitBankFile(ReadBinaryFile(path), &header, &area);
    return area;
  }();
  return blobs;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::vector<char> file =
      fuzz::AssembleBankFile(std::string(reinterpret_cast<const char*>(data), size), Blobs());
  const std::string path =
      fuzz::WriteInput("fuzz-header.bank", reinterpret_cast<const uint8_t*>(file.data()), file.size());
  fuzz::LoadBankExpectingCleanResult(path);
  return 0;
}
