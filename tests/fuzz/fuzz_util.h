// Shared bits of the libFuzzer harnesses: the shipped data they load once, and a check that turns
// a broken library promise (an error that is not INVALID_ARGUMENT & co.) into a crash.
#ifndef TDBN_TESTS_FUZZ_FUZZ_UTIL_H_
#define TDBN_TESTS_FUZZ_FUZZ_UTIL_H_

#include <cstdio>
#include <cstdlib>
#include <string>

#include "absl/status/status.h"

namespace tdbn::fuzz {

// The repository root: $TDBN_SOURCE_DIR, else the compiled-in source dir (harnesses are run from
// anywhere by scripts/fuzz.sh).
inline std::string SourcePath(const std::string& relative) {
  const char* root = std::getenv("TDBN_SOURCE_DIR");
  return std::string(root != nullptr ? root : TDBN_SOURCE_DIR) + "/" + relative;
}

[[noreturn]] inline void Die(const char* what, const absl::Status& status) {
  std::fprintf(stderr, "fuzz setup: %s: %s\n", what, status.ToString().c_str());
  std::abort();
}

// Parsers may reject input only with these codes; anything else (INTERNAL, UNKNOWN, ...) is a bug.
inline void CheckRejection(const absl::Status& status) {
  switch (status.code()) {
    case absl::StatusCode::kOk:
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kFailedPrecondition:
    case absl::StatusCode::kDataLoss:
    case absl::StatusCode::kOutOfRange:
    case absl::StatusCode::kNotFound:
    case absl::StatusCode::kResourceExhausted:
      return;
    default:
      std::fprintf(stderr, "unexpected status: %s\n", status.ToString().c_str());
      std::abort();
  }
}

}  // namespace tdbn::fuzz

#endif  // TDBN_TESTS_FUZZ_FUZZ_UTIL_H_
