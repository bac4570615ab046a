#pragma once

// Error handling for the whole project.
//
//   GP_CHECK(cond) << "message with " << values;   // throws gigapose::Error if !cond
//   GP_THROW() << "message";                        // always throws
//
// The message comes first (it is what a user reads), followed by the failed condition and the
// source location. Use these for preconditions, option checks, file and parse errors. Expected
// negative outcomes (no inliers, empty detection) are reported through Report structs instead.

#include <sstream>
#include <stdexcept>
#include <string>

namespace gigapose {

// The one exception type the project throws for user-visible errors.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

namespace internal {

class ThrowStream {
 public:
  ThrowStream(const char* file, int line, const char* condition)
      : file_(file), line_(line), condition_(condition) {}
  ThrowStream(const ThrowStream&) = delete;
  ThrowStream& operator=(const ThrowStream&) = delete;

  template <typename T>
  ThrowStream& operator<<(const T& value) {
    stream_ << value;
    return *this;
  }

  // Throwing from a destructor is intended: the temporary lives until the end of the
  // full expression, after every << has run.
  [[noreturn]] ~ThrowStream() noexcept(false);

 private:
  const char* file_;
  int line_;
  const char* condition_;
  std::ostringstream stream_;
};

}  // namespace internal
}  // namespace gigapose

#define GP_CHECK(cond) \
  if (cond) {          \
  } else               \
    ::gigapose::internal::ThrowStream(__FILE__, __LINE__, #cond)

#define GP_THROW() ::gigapose::internal::ThrowStream(__FILE__, __LINE__, nullptr)
