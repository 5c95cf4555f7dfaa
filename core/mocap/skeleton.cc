#include "core/mocap/skeleton.h"

namespace tdbn::mocap {

std::string_view DofName(Dof dof) {
  switch (dof) {
    case Dof::kTx:
      return "tx";
    case Dof::kTy:
      return "ty";
    case Dof::kTz:
      return "tz";
    case Dof::kRx:
      return "rx";
    case Dof::kRy:
      return "ry";
    case Dof::kRz:
      return "rz";
  }
  return "?";
}

bool IsRotation(Dof dof) { return dof == Dof::kRx || dof == Dof::kRy || dof == Dof::kRz; }

int Skeleton::FindBone(std::string_view bone_name) const {
  for (size_t i = 0; i < bones.size(); ++i) {
    if (bones[i].name == bone_name) return static_cast<int>(i);
  }
  return -1;
}

std::vector<Channel> Skeleton::Channels() const {
  std::vector<Channel> channels;
  for (size_t i = 0; i < bones.size(); ++i) {
    for (Dof dof : bones[i].dofs) channels.push_back({static_cast<int>(i), dof});
  }
  return channels;
}

int Skeleton::NumChannels() const {
  int n = 0;
  for (const Bone& bone : bones) n += static_cast<int>(bone.dofs.size());
  return n;
}

std::vector<int> Skeleton::ChannelOffsets() const {
  std::vector<int> offsets(bones.size());
  int n = 0;
  for (size_t i = 0; i < bones.size(); ++i) {
    offsets[i] = n;
    n += static_cast<int>(bones[i].dofs.size());
  }
  return offsets;
}

}  // namespace tdbn::mocap
