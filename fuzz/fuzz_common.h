#pragma once

// Shared by the fuzz targets (one LLVMFuzzerTestOneInput per <reader>_fuzzer.cc; docs/FUZZING.md).
//
// The contract a reader must keep on any input: return, or throw gigapose::Error whose message names the file
// (or the text) it was given. Anything else is a finding that stops the fuzzer with a crash report: a sanitizer
// report (ASan/UBSan, built in), an exception of another type (Fail), an error message that does not name the
// input (ExpectNames), or a result that breaks the reader's documented invariants (the targets check them).

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <typeinfo>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"

namespace gigapose::fuzz {

// Prints the finding and aborts (libFuzzer keeps the input as a crash artifact).
[[noreturn]] inline void Fail(const std::string& message) {
  std::fprintf(stderr, "\n==== gigapose fuzz finding: %s\n", message.c_str());
  std::fflush(stderr);
  std::abort();
}

// A private scratch folder for this process: $TMPDIR (scripts/fuzz.sh sets one per target) or /tmp.
inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    std::string pattern = std::string(tmp && *tmp ? tmp : "/tmp") + "/gigapose-fuzz-XXXXXX";
    if (::mkdtemp(pattern.data()) == nullptr) Fail("cannot create a scratch folder from " + pattern);
    return pattern;
  }();
  return dir;
}

// Writes the input as <scratch>/<file_name> and returns its path.
inline std::string WriteInput(const std::string& file_name, const uint8_t* data, size_t size) {
  const std::string path = ScratchDir() + "/" + file_name;
  std::FILE* file = std::fopen(path.c_str(), "wb");
  if (file == nullptr) Fail("cannot write " + path);
  if (size > 0 && std::fwrite(data, 1, size, file) != size) Fail("cannot write " + path);
  std::fclose(file);
  return path;
}

// A reader's error must say which file (or text) was bad. GIGAPOSE_FUZZ_NO_MESSAGE_CHECK=1 turns this off.
inline void ExpectNames(const Error& error, const std::string& what) {
  static const bool enabled = [] {
    const char* off = std::getenv("GIGAPOSE_FUZZ_NO_MESSAGE_CHECK");
    return !(off && std::string(off) == "1");
  }();
  if (enabled && std::string(error.what()).find(what) == std::string::npos) {
    Fail("the error does not name '" + what + "': " + error.what());
  }
}

// Runs `read` (a reader call); gigapose::Error must name `what`; any other exception is a finding.
template <typename F>
void ExpectCleanError(const std::string& what, F&& read) {
  try {
    read();
  } catch (const Error& e) {
    ExpectNames(e, what);
  } catch (const std::exception& e) {
    Fail(std::string("an exception of type ") + typeid(e).name() + " escaped (not gigapose::Error): " + e.what());
  } catch (...) {
    Fail("an exception of unknown type escaped (not gigapose::Error)");
  }
}

// Quiet logging (warnings on every input would flood the fuzzer's output).
inline void QuietLogs() { SetLogLevel(LogLevel::ERROR); }

}  // namespace gigapose::fuzz
