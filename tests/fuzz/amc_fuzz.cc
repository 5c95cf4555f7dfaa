// libFuzzer: ParseAmc of arbitrary text against the shipped CMU skeleton (data/cmu/35.asf); a
// parsed motion must also format and parse back, and go through what tdbn-convert does with it
// (resampling 120 -> 40 fps, BVH that parses back with every frame).
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "absl/strings/string_view.h"
#include "core/data/resample.h"
#include "core/mocap/amc.h"
#include "core/mocap/asf.h"
#include "core/mocap/bvh.h"
#include "tests/fuzz/fuzz_util.h"

namespace {
const tdbn::mocap::Skeleton& Skeleton() {
  static const tdbn::mocap::Skeleton* skeleton = [] {
    auto s = tdbn::mocap::ReadAsfFile(tdbn::fuzz::SourcePath("data/cmu/35.asf"));
    if (!s.ok()) tdbn::fuzz::Die("35.asf", s.status());
    return new tdbn::mocap::Skeleton(*std::move(s));
  }();
  return *skeleton;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const absl::string_view text(reinterpret_cast<const char*>(data), size);
  auto motion = tdbn::mocap::ParseAmc(text, Skeleton(), "fuzz.amc");
  tdbn::fuzz::CheckRejection(motion.status());
  if (motion.ok()) {
    auto again = tdbn::mocap::ParseAmc(tdbn::mocap::FormatAmc(Skeleton(), *motion), Skeleton(),
                                       "formatted.amc");
    if (!again.ok()) tdbn::fuzz::Die("FormatAmc output does not parse", again.status());
    auto resampled = tdbn::data::Resample(Skeleton(), *motion, 40.0);
    if (!resampled.ok()) tdbn::fuzz::Die("Resample to 40 fps", resampled.status());
    // Root translations near the limit plus the skeleton's root position can be beyond what BVH
    // may hold; then FormatBvh must say so, and otherwise its output must parse.
    auto text = tdbn::mocap::FormatBvh(Skeleton(), *resampled);
    tdbn::fuzz::CheckRejection(text.status());
    if (text.ok()) {
      auto clip = tdbn::mocap::ParseBvh(*text, "fuzz.bvh");
      if (!clip.ok()) tdbn::fuzz::Die("FormatBvh output does not parse", clip.status());
      if (clip->frames.rows() != resampled->num_frames()) std::abort();
    }
  }
  return 0;
}
