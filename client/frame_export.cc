#include "client/frame_export.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/motion_client.h"
#include "core/mocap/rotation.h"

namespace tdbn::client {
namespace {

bool Finite(const v1::Vec3& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}
Eigen::Vector3d ToEigen(const v1::Vec3& v) { return {v.x(), v.y(), v.z()}; }

std::optional<mocap::Dof> FromProtoDof(v1::Dof dof) {
  switch (dof) {
    case v1::DOF_TX:
      return mocap::Dof::kTx;
    case v1::DOF_TY:
      return mocap::Dof::kTy;
    case v1::DOF_TZ:
      return mocap::Dof::kTz;
    case v1::DOF_RX:
      return mocap::Dof::kRx;
    case v1::DOF_RY:
      return mocap::Dof::kRy;
    case v1::DOF_RZ:
      return mocap::Dof::kRz;
    default:
      return std::nullopt;
  }
}

int TranslationAxis(mocap::Dof dof) {
  switch (dof) {
    case mocap::Dof::kTx:
      return 0;
    case mocap::Dof::kTy:
      return 1;
    case mocap::Dof::kTz:
      return 2;
    default:
      return -1;
  }
}

int RotationAxis(mocap::Dof dof) {
  switch (dof) {
    case mocap::Dof::kRx:
      return 0;
    case mocap::Dof::kRy:
      return 1;
    case mocap::Dof::kRz:
      return 2;
    default:
      return -1;
  }
}

}  // namespace

absl::StatusOr<mocap::Skeleton> SkeletonFromProto(const v1::Skeleton& proto) {
  mocap::Skeleton s;
  s.name = proto.name();
  s.mass = proto.mass();
  s.length_unit = proto.length_unit() > 0 ? proto.length_unit() : 1.0;
  s.degrees = true;
  if (proto.bones_size() == 0) return absl::InvalidArgumentError("skeleton has no bones");
  if (!Finite(proto.root_position()) || !Finite(proto.root_orientation_deg())) {
    return absl::InvalidArgumentError("skeleton root rest pose is not finite");
  }
  s.root_position = ToEigen(proto.root_position());
  s.root_orientation_deg = ToEigen(proto.root_orientation_deg());
  const int n = proto.bones_size();
  for (int i = 0; i < n; ++i) {
    const v1::Bone& b = proto.bones(i);
    auto fail = [&](absl::string_view what) {
      return absl::InvalidArgumentError(
          absl::StrCat("skeleton bone ", i, " '", b.name(), "': ", what));
    };
    mocap::Bone bone;
    bone.name = b.name();
    bone.id = b.id();
    if (bone.name.empty()) return fail("no name");
    if (!Finite(b.direction()) || !Finite(b.axis_deg()) || !std::isfinite(b.length())) {
      return fail("non-finite geometry");
    }
    bone.direction = ToEigen(b.direction());
    bone.length = b.length();
    bone.axis_deg = ToEigen(b.axis_deg());
    bone.axis_order = b.axis_order().empty() ? "XYZ" : b.axis_order();
    for (int d : b.dofs()) {
      std::optional<mocap::Dof> dof = FromProtoDof(static_cast<v1::Dof>(d));
      if (!dof) return fail("unspecified dof");
      bone.dofs.push_back(*dof);
    }
    bone.parent = b.parent();
    // Any order that is a tree: an ASF may list a bone before its parent.
    if (i == 0 ? bone.parent != -1 : (bone.parent < 0 || bone.parent >= n || bone.parent == i)) {
      return fail(absl::StrCat("bad parent index ", bone.parent));
    }
    s.bones.push_back(std::move(bone));
  }
  for (int i = 1; i < n; ++i) {
    int steps = 0;
    for (int b = i; b != 0; b = s.bones[b].parent) {
      if (++steps > n) {
        return absl::InvalidArgumentError(
            absl::StrCat("skeleton bone ", i, " '", s.bones[i].name, "': in a parent cycle"));
      }
    }
  }
  // Children from the parents (the message's children lists are redundant; this keeps them
  // consistent by construction).
  for (int i = 1; i < n; ++i) s.bones[s.bones[i].parent].children.push_back(i);
  return s;
}

absl::StatusOr<ChannelMapper> ChannelMapper::Create(const v1::ModelInfo& model) {
  ChannelMapper m;
  absl::StatusOr<mocap::Skeleton> skeleton = SkeletonFromProto(model.skeleton());
  if (!skeleton.ok()) return skeleton.status();
  m.skeleton_ = std::move(*skeleton);
  m.root_motion_ = model.root_motion();
  m.num_joint_angles_ = model.joint_channels_size();
  const std::vector<mocap::Channel> channels = m.skeleton_.Channels();
  m.source_.assign(channels.size(), -1);
  int rotation = 0;
  for (size_t c = 0; c < channels.size(); ++c) {
    const mocap::Channel& ch = channels[c];
    if (ch.bone == 0 && TranslationAxis(ch.dof) >= 0) {
      m.source_[c] = -1 - TranslationAxis(ch.dof);
      continue;
    }
    if (ch.bone == 0 && rotation < 3) {
      m.root_rotation_channels_[rotation] = static_cast<int>(c);
      m.root_rotation_axes_[rotation] = RotationAxis(ch.dof);
      ++rotation;
    }
    int found = -1;
    for (int j = 0; j < model.joint_channels_size(); ++j) {
      const v1::Channel& jc = model.joint_channels(j);
      if (jc.bone() == ch.bone && FromProtoDof(jc.dof()) == ch.dof) {
        found = j;
        break;
      }
    }
    if (found < 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          "model '", model.name(), "': skeleton channel ", m.skeleton_.bones[ch.bone].name, ".",
          std::string(mocap::DofName(ch.dof)), " is not among the joint channels"));
    }
    m.source_[c] = found;
  }
  if (m.root_motion_ && rotation != 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("model '", model.name(), "': root motion needs 3 root rotation dofs"));
  }
  return m;
}

absl::Status ChannelMapper::ToChannels(const v1::Frame& frame, double* channels) {
  if (frame.joint_angles_deg_size() != num_joint_angles_) {
    return absl::InvalidArgumentError(absl::StrCat("frame ", frame.index(), ": ",
                                                   frame.joint_angles_deg_size(),
                                                   " joint angles, model has ", num_joint_angles_));
  }
  Eigen::Vector3d root = skeleton_.root_position;
  if (root_motion_ && frame.has_root()) root = ToEigen(frame.root().position());
  for (size_t c = 0; c < source_.size(); ++c) {
    const int src = source_[c];
    channels[c] = src >= 0 ? frame.joint_angles_deg(src) : root[-1 - src];
  }
  if (root_motion_) {
    std::array<double, 3> relative;
    for (int k = 0; k < 3; ++k) relative[k] = channels[root_rotation_channels_[k]];
    const Eigen::Matrix3d r = mocap::AxisRotation(1, frame.root().heading_deg()) *
                              mocap::EulerRotation(root_rotation_axes_, relative);
    const std::array<double, 3> absolute =
        mocap::EulerAngles(r, root_rotation_axes_, previous_root_);
    previous_root_ = absolute;
    for (int k = 0; k < 3; ++k) channels[root_rotation_channels_[k]] = absolute[k];
  }
  return absl::OkStatus();
}

absl::StatusOr<mocap::Motion> FramesToMotion(const v1::ModelInfo& model,
                                             const std::vector<v1::Frame>& frames) {
  absl::StatusOr<ChannelMapper> mapper = ChannelMapper::Create(model);
  if (!mapper.ok()) return mapper.status();
  mocap::Motion motion;
  motion.fps = model.fps() > 0 ? model.fps() : 40.0;
  motion.frames.resize(static_cast<Eigen::Index>(frames.size()), mapper->num_channels());
  for (size_t i = 0; i < frames.size(); ++i) {
    absl::Status s = mapper->ToChannels(frames[i], motion.frames.row(i).data());
    if (!s.ok()) return s;
  }
  return motion;
}

std::string FormatFramesCsv(const v1::ModelInfo& model, const std::vector<v1::Frame>& frames) {
  std::string out = "index,time_s,control";
  for (const v1::Channel& c : model.joint_channels()) {
    absl::StrAppend(&out, ",",
                    c.name().empty() ? absl::StrCat(c.bone_name(), ".", c.dof()) : c.name());
  }
  if (model.root_motion()) absl::StrAppend(&out, ",root.x,root.y,root.z,root.heading_deg");
  out += "\n";
  for (const v1::Frame& f : frames) {
    absl::StrAppend(&out, f.index(), ",", absl::StrFormat("%.6f", f.timestamp_ns() / 1e9), ",",
                    ControlToString(f.control()));
    for (float a : f.joint_angles_deg()) absl::StrAppend(&out, ",", absl::StrFormat("%.4f", a));
    if (model.root_motion()) {
      const v1::RootMotion& r = f.root();
      absl::StrAppend(&out, absl::StrFormat(",%.4f,%.4f,%.4f,%.4f", r.position().x(),
                                            r.position().y(), r.position().z(), r.heading_deg()));
    }
    out += "\n";
  }
  return out;
}

double BvhScaleCentimetres(const mocap::Skeleton& skeleton) {
  // CMU ASF: `:units length 0.45` means 1 unit = 1/0.45 inch.
  return skeleton.length_unit > 0 ? 2.54 / skeleton.length_unit : 1.0;
}

}  // namespace tdbn::client
