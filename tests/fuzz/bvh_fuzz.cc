// libFuzzer: ParseBvh on arbitrary text, then forward kinematics on the first and last frame of
// whatever parses.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "absl/strings/string_view.h"
#include "core/mocap/bvh.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const absl::string_view text(reinterpret_cast<const char*>(data), size);
  auto clip = tdbn::mocap::ParseBvh(text, "fuzz.bvh");
  tdbn::fuzz::CheckRejection(clip.status());
  if (clip.ok() && clip->frames.rows() > 0) {
    std::vector<Eigen::Vector3d> joints, end_sites;
    tdbn::mocap::BvhForwardKinematics(*clip, 0, &joints, &end_sites);
    tdbn::mocap::BvhForwardKinematics(*clip, static_cast<int>(clip->frames.rows()) - 1, &joints,
                                      &end_sites);
  }
  return 0;
}
