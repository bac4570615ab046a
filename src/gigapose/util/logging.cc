#include "gigapose/util/logging.h"

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <mutex>

namespace gigapose {
namespace {

LogLevel LevelFromEnvironment() {
  const char* value = std::getenv("GIGAPOSE_LOG_LEVEL");
  if (value == nullptr) return LogLevel::INFO;
  if (std::strcmp(value, "DEBUG") == 0) return LogLevel::DEBUG;
  if (std::strcmp(value, "WARNING") == 0) return LogLevel::WARNING;
  if (std::strcmp(value, "ERROR") == 0) return LogLevel::ERROR;
  return LogLevel::INFO;
}

std::atomic<int>& Threshold() {
  static std::atomic<int> threshold{static_cast<int>(LevelFromEnvironment())};
  return threshold;
}

std::mutex& LogMutex() {
  static std::mutex mutex;
  return mutex;
}

}  // namespace

void SetLogLevel(LogLevel level) { Threshold() = static_cast<int>(level); }
LogLevel GetLogLevel() { return static_cast<LogLevel>(Threshold().load()); }

namespace internal {

LogMessage::~LogMessage() {
  static const char* kNames[] = {"debug", "info", "warning", "error"};
  std::lock_guard<std::mutex> lock(LogMutex());
  std::cerr << "[gigapose " << kNames[static_cast<int>(level_)] << "] " << stream_.str() << std::endl;
}

}  // namespace internal
}  // namespace gigapose
