#pragma once

// Minimal logging to stderr. Library code never writes to stdout (stdout is for command results).
//
//   GP_LOG(INFO) << "rendered " << n << " templates";
//   GP_LOG(WARNING) << "...";
//
// The level threshold is set by SetLogLevel() or the GIGAPOSE_LOG_LEVEL environment variable
// (DEBUG, INFO, WARNING, ERROR; default INFO).

#include <sstream>

namespace gigapose {

enum class LogLevel { DEBUG = 0, INFO = 1, WARNING = 2, ERROR = 3 };

void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();

namespace internal {

class LogMessage {
 public:
  explicit LogMessage(LogLevel level) : level_(level) {}
  ~LogMessage();
  template <typename T>
  LogMessage& operator<<(const T& value) {
    stream_ << value;
    return *this;
  }

 private:
  LogLevel level_;
  std::ostringstream stream_;
};

}  // namespace internal
}  // namespace gigapose

#define GP_LOG(level)                                                      \
  if (::gigapose::LogLevel::level < ::gigapose::GetLogLevel()) {           \
  } else                                                                   \
    ::gigapose::internal::LogMessage(::gigapose::LogLevel::level)
