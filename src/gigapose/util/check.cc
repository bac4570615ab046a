#include "gigapose/util/check.h"

#include <cstring>

namespace gigapose::internal {

ThrowStream::~ThrowStream() noexcept(false) {
  std::string message = stream_.str();
  if (message.empty()) message = "internal error";
  const char* base = std::strrchr(file_, '/');
  std::ostringstream full;
  full << message << " [";
  if (condition_ != nullptr) full << "check '" << condition_ << "' failed at ";
  full << (base ? base + 1 : file_) << ":" << line_ << "]";
  throw Error(full.str());
}

}  // namespace gigapose::internal
