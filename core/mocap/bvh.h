// Biovision Hierarchy (BVH): export of an ASF skeleton + motion, and a reader with forward
// kinematics so that exported files can be checked (and BVH clips inspected) without other tools.
#ifndef TDBN_CORE_MOCAP_BVH_H_
#define TDBN_CORE_MOCAP_BVH_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/mocap/motion.h"
#include "core/mocap/skeleton.h"

namespace tdbn::mocap {

struct BvhWriteOptions {
  // ASF length units → BVH units. CMU files say `length 0.45`: one unit is 1/0.45 in, so to
  // centimetres the scale is 2.54 / 0.45 = 5.64.
  double scale = 1.0;
};

// One JOINT per ASF bone (ROOT = ASF root), OFFSET = parent's length * direction, End Site on
// leaves; root CHANNELS 6 (Xposition Yposition Zposition Zrotation Xrotation Yrotation), every
// other joint 3 (Zrotation Xrotation Yrotation). Rotations are the bones' local C*M*C^-1, unwrapped
// from frame to frame. Frame Time = 1 / motion.fps. INVALID_ARGUMENT naming the joint, the
// channel and the frame (counted from 0) instead of a file ParseBvh would refuse: a value beyond
// kMaxMagnitude (e.g. a root position of 1e6 ASF units at scale 10) or not finite, or a frame
// rate that is not positive.
absl::StatusOr<std::string> FormatBvh(const Skeleton& skeleton, const Motion& motion,
                                      const BvhWriteOptions& options = {});

enum class BvhChannel { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };

struct BvhJoint {
  std::string name;
  int parent = -1;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<BvhChannel> channels;
  int first_channel = 0;  // column of channels[0] in BvhClip::frames
  std::optional<Eigen::Vector3d> end_site;
};

struct BvhClip {
  std::vector<BvhJoint> joints;  // parents before children
  double frame_time = 0;
  FrameMatrix frames;  // num_frames x total channels
  int num_channels() const { return static_cast<int>(frames.cols()); }
};

// INVALID_ARGUMENT "file:line: message" on malformed input (unbalanced braces, unknown channel
// names, frame count or value count mismatch, non-finite numbers, > 10M frames).
absl::StatusOr<BvhClip> ParseBvh(absl::string_view text, absl::string_view filename);
absl::StatusOr<BvhClip> ReadBvhFile(const std::string& path);

// World positions of every joint and of each joint's end site (zero where it has none) for one
// frame: global_j = global_parent * T(offset + position channels) * R(rotation channels in listed
// order, the first listed outermost).
void BvhForwardKinematics(const BvhClip& clip, int frame, std::vector<Eigen::Vector3d>* joints,
                          std::vector<Eigen::Vector3d>* end_sites);

}  // namespace tdbn::mocap

#endif  // TDBN_CORE_MOCAP_BVH_H_
