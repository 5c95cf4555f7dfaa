// Whole-file reads with a size limit and atomic whole-file writes (temp file, fsync, rename), so a
// crash or a full disk never leaves a partial file at the destination.
#ifndef TDBN_CORE_UTIL_FILE_H_
#define TDBN_CORE_UTIL_FILE_H_

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace tdbn::util {

inline constexpr int64_t kDefaultMaxFileBytes = int64_t{1} << 30;  // 1 GiB

// NOT_FOUND if missing, INVALID_ARGUMENT if not a regular file or larger than `max_bytes`.
absl::StatusOr<std::string> ReadFile(const std::string& path,
                                     int64_t max_bytes = kDefaultMaxFileBytes);

// Writes `contents` to `path` via a temporary file in the same directory. On any failure the
// destination is untouched and the temporary removed.
absl::Status WriteFileAtomically(const std::string& path, std::string_view contents);

}  // namespace tdbn::util

#endif  // TDBN_CORE_UTIL_FILE_H_
