// Helpers shared by the mocap tests: the shipped CMU files, read once per process.
#ifndef TDBN_TESTS_MOCAP_TEST_UTIL_H_
#define TDBN_TESTS_MOCAP_TEST_UTIL_H_

#include <string>

#include "core/util/file.h"

namespace tdbn::mocap::testing {

inline std::string ReadData(const std::string& name) {
  absl::StatusOr<std::string> text = util::ReadFile("data/cmu/" + name);
  return text.ok() ? *text : std::string();
}

}  // namespace tdbn::mocap::testing

#endif  // TDBN_TESTS_MOCAP_TEST_UTIL_H_
