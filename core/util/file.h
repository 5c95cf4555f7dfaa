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

// Writes `contents` to `path` via a temporary file in the same directory (fsync, then rename). On
// any failure the destination is untouched and the temporary removed; errors name `path`. When
// `path` is a symbolic link, the file it points to is replaced (the temporary goes in that file's
// directory) and the link kept. An existing file keeps its permission bits; a new one gets 0644
// less the umask.
absl::Status WriteFileAtomically(const std::string& path, std::string_view contents);

}  // namespace tdbn::util

#endif  // TDBN_CORE_UTIL_FILE_H_
