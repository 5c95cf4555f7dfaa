// Acclaim Skeleton File (ASF) reader: text → Skeleton, with every defect reported as
// INVALID_ARGUMENT "file:line: message".
#ifndef TDBN_CORE_MOCAP_ASF_H_
#define TDBN_CORE_MOCAP_ASF_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/mocap/skeleton.h"

namespace tdbn::mocap {

// Sections: :version :name :units :documentation :root :bonedata :hierarchy (others, e.g. :skin,
// are skipped). Bones keep ASF order after the root; angles are stored in degrees even when the
// file says `angle rad`.
absl::StatusOr<Skeleton> ParseAsf(absl::string_view text, absl::string_view filename);

// Reads and parses `path` (files above 64 MiB are rejected).
absl::StatusOr<Skeleton> ReadAsfFile(const std::string& path);

// Parses an ASF/AMC axis order such as "XYZ" into axis indices in application order.
bool ParseAxisOrder(absl::string_view text, std::string* normalized, int axes[3]);

}  // namespace tdbn::mocap

#endif  // TDBN_CORE_MOCAP_ASF_H_
