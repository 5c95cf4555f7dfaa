// Acclaim Motion Capture (AMC) reader and writer. Each frame is validated against the ASF skeleton
// and stored in the skeleton's canonical channel order (ASF bone order, not AMC line order).
#ifndef TDBN_CORE_MOCAP_AMC_H_
#define TDBN_CORE_MOCAP_AMC_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/mocap/motion.h"
#include "core/mocap/skeleton.h"

namespace tdbn::mocap {

inline constexpr int kMaxAmcFrames = 10'000'000;

// Every frame must list each bone that has dofs exactly once with exactly its dof count of finite
// values; frames are numbered 1, 2, 3, ... Angles in `:RADIANS` files are converted to degrees.
// AMC does not store a frame rate: `fps` (CMU: 120) is recorded in the result.
absl::StatusOr<Motion> ParseAmc(absl::string_view text, const Skeleton& skeleton,
                                absl::string_view filename, double fps = 120.0);

// Reads and parses `path` (files above 1 GiB are rejected).
absl::StatusOr<Motion> ReadAmcFile(const std::string& path, const Skeleton& skeleton,
                                   double fps = 120.0);

// AMC text (:FULLY-SPECIFIED, :DEGREES, bones in ASF order) that ParseAmc reads back.
std::string FormatAmc(const Skeleton& skeleton, const Motion& motion);

}  // namespace tdbn::mocap

#endif  // TDBN_CORE_MOCAP_AMC_H_
