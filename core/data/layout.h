// The feature layout a model learns: the paper's 59 joint angles (every channel but the root's
// translation), optionally 4 root-motion features, and their split into the five body parts.
#ifndef TDBN_CORE_DATA_LAYOUT_H_
#define TDBN_CORE_DATA_LAYOUT_H_

#include <array>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/mocap/skeleton.h"

namespace tdbn::data {

// Fixed order: the model's part RBMs and its visible layer follow it.
enum class BodyPart { kTrunk = 0, kLeftArm = 1, kRightArm = 2, kLeftLeg = 3, kRightLeg = 4 };
inline constexpr int kNumBodyParts = 5;
const char* BodyPartName(BodyPart part);  // "trunk", "left_arm", ...
// l/r hand, fingers or thumb: bones whose CMU captures hold marker flips (single-frame jumps of up
// to 178 deg), so figures of motion quality are given with and without them.
bool IsHandBone(const std::string& name);

// Root-motion features, appended after the joint channels when enabled (Taylor et al. 2007):
// ground-plane velocity in the body's heading frame (forward, lateral; length units per frame),
// heading rate (degrees per frame) and root height. In this mode the root's rotation channels are
// stored relative to the heading, so the heading itself is carried only by its rate.
enum class RootFeature {
  kForwardVelocity = 0,
  kLateralVelocity = 1,
  kHeadingRate = 2,
  kHeight = 3
};
inline constexpr int kNumRootFeatures = 4;

struct ChannelLayout {
  std::vector<mocap::Channel> joint_channels;  // canonical order, root translation removed (59)
  // Cache: per joint channel, its index in Skeleton::Channels() (MakeLayout fills it; when empty,
  // e.g. in a layout read back from a model file, users recompute it from joint_channels).
  std::vector<int> channel_index;
  std::vector<std::string> feature_names;  // "lfemur.rx", ..., "root.forward_velocity"
  bool root_motion = false;
  // Indices into the feature vector per BodyPart; root-motion features belong to the trunk.
  std::array<std::vector<int>, kNumBodyParts> part_features;

  int num_joint_channels() const { return static_cast<int>(joint_channels.size()); }
  int num_features() const { return num_joint_channels() + (root_motion ? kNumRootFeatures : 0); }
};

// Derives the layout from bone names (trunk: root and the spine/neck/head bones; arms: l/r
// clavicle..thumb; legs: l/r hipjoint..toes). Fails on a skeleton whose bones it cannot assign.
absl::StatusOr<ChannelLayout> MakeLayout(const mocap::Skeleton& skeleton, bool root_motion);

// Fills `layout->channel_index` from the skeleton (e.g. after reading a model file, which does not
// store the cache), so that generation does not search the skeleton for every channel of every
// frame. Channels the skeleton lacks get -1 (a checked model has none).
void CacheChannelIndex(const mocap::Skeleton& skeleton, ChannelLayout* layout);

// True when `other` has the same joint channels (bone names and dofs) as the layout's skeleton, so
// its clips can be learned together (e.g. CMU subjects 35 and 13).
absl::Status CheckCompatible(const mocap::Skeleton& layout_skeleton, const mocap::Skeleton& other);

}  // namespace tdbn::data

#endif  // TDBN_CORE_DATA_LAYOUT_H_
