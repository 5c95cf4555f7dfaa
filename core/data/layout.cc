#include "core/data/layout.h"

#include <optional>

#include "absl/strings/str_cat.h"

namespace tdbn::data {
namespace {

constexpr const char* kTrunkBones[] = {"root",      "lowerback", "upperback", "thorax",
                                       "lowerneck", "upperneck", "head"};
constexpr const char* kArmBones[] = {"clavicle", "humerus", "radius", "wrist",
                                     "hand",     "fingers", "thumb"};
constexpr const char* kHandBones[] = {"hand", "fingers", "thumb"};
constexpr const char* kLegBones[] = {"hipjoint", "femur", "tibia", "foot", "toes"};
constexpr const char* kRootFeatureNames[] = {"root.forward_velocity", "root.lateral_velocity",
                                             "root.heading_rate", "root.height"};

template <size_t N>
bool In(const std::string& name, const char* const (&list)[N]) {
  for (const char* entry : list) {
    if (name == entry) return true;
  }
  return false;
}

// Which part a bone belongs to, from its ASF name alone.
std::optional<BodyPart> PartOfBone(const std::string& name) {
  if (In(name, kTrunkBones)) return BodyPart::kTrunk;
  if (name.size() < 2 || (name[0] != 'l' && name[0] != 'r')) return std::nullopt;
  const bool left = name[0] == 'l';
  const std::string rest = name.substr(1);
  if (In(rest, kArmBones)) return left ? BodyPart::kLeftArm : BodyPart::kRightArm;
  if (In(rest, kLegBones)) return left ? BodyPart::kLeftLeg : BodyPart::kRightLeg;
  return std::nullopt;
}

}  // namespace

bool IsHandBone(const std::string& name) {
  return name.size() > 1 && (name[0] == 'l' || name[0] == 'r') && In(name.substr(1), kHandBones);
}

const char* BodyPartName(BodyPart part) {
  switch (part) {
    case BodyPart::kTrunk:
      return "trunk";
    case BodyPart::kLeftArm:
      return "left_arm";
    case BodyPart::kRightArm:
      return "right_arm";
    case BodyPart::kLeftLeg:
      return "left_leg";
    case BodyPart::kRightLeg:
      return "right_leg";
  }
  return "?";
}

void CacheChannelIndex(const mocap::Skeleton& skeleton, ChannelLayout* layout) {
  const std::vector<mocap::Channel> channels = skeleton.Channels();
  layout->channel_index.assign(layout->joint_channels.size(), -1);
  for (size_t i = 0; i < layout->joint_channels.size(); ++i) {
    const mocap::Channel& c = layout->joint_channels[i];
    for (size_t index = 0; index < channels.size(); ++index) {
      if (channels[index].bone == c.bone && channels[index].dof == c.dof) {
        layout->channel_index[i] = static_cast<int>(index);
        break;
      }
    }
  }
}

absl::StatusOr<ChannelLayout> MakeLayout(const mocap::Skeleton& skeleton, bool root_motion) {
  if (skeleton.bones.empty() || skeleton.bones[0].name != "root") {
    return absl::InvalidArgumentError("skeleton has no root bone");
  }
  ChannelLayout layout;
  layout.root_motion = root_motion;
  const std::vector<mocap::Channel> channels = skeleton.Channels();
  for (size_t index = 0; index < channels.size(); ++index) {
    const mocap::Channel& c = channels[index];
    if (c.bone == 0 && !mocap::IsRotation(c.dof)) continue;  // root translation is not learned
    const mocap::Bone& bone = skeleton.bones[c.bone];
    if (c.bone != 0 && !mocap::IsRotation(c.dof)) {
      return absl::InvalidArgumentError(
          absl::StrCat("bone '", bone.name, "' has a translation dof; only rotations are learned"));
    }
    std::optional<BodyPart> part = PartOfBone(bone.name);
    if (!part) {
      return absl::InvalidArgumentError(
          absl::StrCat("cannot assign bone '", bone.name, "' to a body part"));
    }
    layout.part_features[static_cast<int>(*part)].push_back(layout.num_joint_channels());
    layout.joint_channels.push_back(c);
    layout.channel_index.push_back(static_cast<int>(index));
    layout.feature_names.push_back(
        absl::StrCat(bone.name, ".", std::string(mocap::DofName(c.dof))));
  }
  for (size_t b = 0; b < skeleton.bones.size(); ++b) {
    if (!PartOfBone(skeleton.bones[b].name)) {
      return absl::InvalidArgumentError(
          absl::StrCat("cannot assign bone '", skeleton.bones[b].name, "' to a body part"));
    }
  }
  int root_rotations = 0;
  for (mocap::Dof d : skeleton.bones[0].dofs) root_rotations += mocap::IsRotation(d) ? 1 : 0;
  if (root_motion) {
    if (root_rotations != 3) {
      return absl::InvalidArgumentError("root motion needs a root with three rotation dofs");
    }
    int translations = 0;
    for (mocap::Dof d : skeleton.bones[0].dofs) translations += mocap::IsRotation(d) ? 0 : 1;
    if (translations != 3) {
      return absl::InvalidArgumentError("root motion needs a root with tx, ty and tz");
    }
    for (int k = 0; k < kNumRootFeatures; ++k) {
      layout.part_features[static_cast<int>(BodyPart::kTrunk)].push_back(
          layout.num_joint_channels() + k);
      layout.feature_names.push_back(kRootFeatureNames[k]);
    }
  }
  for (int p = 0; p < kNumBodyParts; ++p) {
    if (layout.part_features[p].empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("body part '", BodyPartName(static_cast<BodyPart>(p)), "' has no channels"));
    }
  }
  return layout;
}

absl::Status CheckCompatible(const mocap::Skeleton& layout_skeleton, const mocap::Skeleton& other) {
  if (layout_skeleton.bones.size() != other.bones.size()) {
    return absl::InvalidArgumentError(absl::StrCat("skeleton '", other.name, "' has ",
                                                   other.bones.size(), " bones, expected ",
                                                   layout_skeleton.bones.size()));
  }
  for (size_t b = 0; b < other.bones.size(); ++b) {
    const mocap::Bone& x = layout_skeleton.bones[b];
    const mocap::Bone& y = other.bones[b];
    if (x.name != y.name || x.dofs != y.dofs) {
      return absl::InvalidArgumentError(absl::StrCat(
          "bone ", b, " is '", y.name, "' with different dofs or name; expected '", x.name, "'"));
    }
  }
  return absl::OkStatus();
}

}  // namespace tdbn::data
