// libFuzzer: ParseAsf on arbitrary text must return a Skeleton or an error, never crash or hang.
// A skeleton that parses is then used the way tdbn-convert uses one: forward kinematics of a rest
// and a bent frame, written as BVH, which must parse back with one joint per bone.
#include <cstddef>
#include <cstdint>

#include "absl/strings/string_view.h"
#include "core/mocap/asf.h"
#include "core/mocap/bvh.h"
#include "core/mocap/fk.h"
#include "core/mocap/motion.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace mocap = tdbn::mocap;
  const absl::string_view text(reinterpret_cast<const char*>(data), size);
  auto skeleton = mocap::ParseAsf(text, "fuzz.asf");
  tdbn::fuzz::CheckRejection(skeleton.status());
  if (!skeleton.ok()) return 0;
  mocap::Motion motion;
  motion.frames = mocap::FrameMatrix::Zero(2, skeleton->NumChannels());
  for (int c = 0; c < skeleton->NumChannels(); ++c) motion.frames(1, c) = 10.0 * (c % 7) - 30.0;
  const mocap::Kinematics kinematics(*skeleton);
  mocap::Pose pose;
  for (int f = 0; f < motion.num_frames(); ++f)
    kinematics.Compute(motion.frames.row(f).data(), &pose);
  // A skeleton may be too large for BVH (a root position near the limit plus a translation); then
  // FormatBvh must say so, and otherwise its output must parse.
  auto bvh = mocap::FormatBvh(*skeleton, motion);
  tdbn::fuzz::CheckRejection(bvh.status());
  if (!bvh.ok()) return 0;
  auto clip = mocap::ParseBvh(*bvh, "formatted.bvh");
  if (!clip.ok()) tdbn::fuzz::Die("FormatBvh output does not parse", clip.status());
  if (clip->joints.size() != skeleton->bones.size() || clip->frames.rows() != 2) {
    std::fprintf(stderr, "FormatBvh: %zu joints and %ld frames for %zu bones and 2 frames\n",
                 clip->joints.size(), static_cast<long>(clip->frames.rows()),
                 skeleton->bones.size());
    std::abort();
  }
  return 0;
}
