#pragma once

// Errors and message formatting.
//
// Expected failures (no face, too few inliers, a fit that diverged) are return values or a Summary.
// Bad input that makes a command unable to proceed throws InputError; a wrong command line throws
// UsageError; a broken invariant throws Error. The dispatcher (colmap_ext/exe/cli.h) turns each into a
// single `error: ...` line and an exit code (UsageError 2, everything else 1).

#include <sstream>
#include <stdexcept>
#include <string>

namespace dpface {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Bad input data: a missing or corrupt file, no face, too few views, an unwritable folder.
class InputError : public Error {
 public:
  using Error::Error;
};

// A bad command line: unknown command or flag, a flag value that does not parse or is out of range.
class UsageError : public Error {
 public:
  using Error::Error;
};

// Concatenates its arguments with operator<<.
template <typename... Args>
std::string StrCat(const Args&... args) {
  std::ostringstream stream;
  (stream << ... << args);
  return stream.str();
}

// `value` with `digits` digits after the point (std::fixed), for messages.
inline std::string FixedDigits(double value, int digits) {
  std::ostringstream stream;
  stream.setf(std::ios::fixed);
  stream.precision(digits);
  stream << value;
  return stream.str();
}

}  // namespace dpface

// Throws dpface::Error when an invariant does not hold. For bad input use InputError explicitly.
#define DPFACE_CHECK(condition, ...)                                                   \
  do {                                                                                 \
    if (!(condition)) {                                                                \
      throw ::dpface::Error(::dpface::StrCat("internal check failed: " #condition " (", \
                                             __FILE__, ":", __LINE__, ") ",            \
                                             ##__VA_ARGS__));                          \
    }                                                                                  \
  } while (false)
