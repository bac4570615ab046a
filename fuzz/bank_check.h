#pragma once

// What a template-bank target checks: the reader either throws gigapose::Error naming the file, or returns a bank
// that passes TemplateBank::Check (the reader runs it; the target runs it again).

#include <string>

#include "fuzz_common.h"
#include "gigapose/pipeline/template_bank.h"

namespace gigapose::fuzz {

inline void LoadBankExpectingCleanResult(const std::string& path) {
  ExpectCleanError(path, [&] {
    const TemplateBank bank = TemplateBank::Load(path);
    try {
      bank.Check();
    } catch (const Error& e) {
      Fail(std::string("a bank that fails Check() was returned: ") + e.what());
    }
  });
}

}  // namespace gigapose::fuzz
