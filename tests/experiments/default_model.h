// The default recipe's model for behaviour tests: trained once with tdbn-train into the build
// tree and reused until models/default.recipe (or tdbn-train) is newer than the cached file.
#ifndef TDBN_TESTS_EXPERIMENTS_DEFAULT_MODEL_H_
#define TDBN_TESTS_EXPERIMENTS_DEFAULT_MODEL_H_

#include <filesystem>

#include "absl/status/statusor.h"

namespace tdbn::testing {

// TDBN_SOURCE_DIR and TDBN_BINARY_DIR (set by ctest).
absl::StatusOr<std::filesystem::path> SourceDir();
absl::StatusOr<std::filesystem::path> BinaryDir();

// Path of the cached default model (experiments_cache/default.tdbn), trained first if needed;
// the training log is experiments_cache/train.log.
absl::StatusOr<std::filesystem::path> DefaultModelPath();

}  // namespace tdbn::testing

#endif  // TDBN_TESTS_EXPERIMENTS_DEFAULT_MODEL_H_
