// Fuzz target: the template bank reader (pipeline/template_bank.h TemplateBank::Load) on raw file bytes. A bank
// that loads has passed TemplateBank::Check (the reader runs it), which the target runs again.

#include <cstddef>
#include <cstdint>

#include "bank_check.h"
#include "fuzz_common.h"

using namespace gigapose;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzz::WriteInput("fuzz-input.bank", data, size);
  fuzz::LoadBankExpectingCleanResult(path);
  return 0;
}
