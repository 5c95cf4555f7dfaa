#include "core/mocap/fk.h"

#include "core/mocap/asf.h"
#include "core/mocap/rotation.h"

namespace tdbn::mocap {
namespace {

Eigen::Matrix3d AxisFrame(const std::string& order, const Eigen::Vector3d& angles_deg) {
  int axes[3] = {0, 1, 2};
  std::string normalized;
  if (!ParseAxisOrder(order, &normalized, axes)) {
    axes[0] = 0, axes[1] = 1, axes[2] = 2;
  }
  // The i-th listed angle belongs to the i-th letter of the order (CMU files all use XYZ).
  const double deg[3] = {angles_deg[0], angles_deg[1], angles_deg[2]};
  return EulerRotation(axes, deg, 3);
}

}  // namespace

Kinematics::Kinematics(const Skeleton& skeleton) : skeleton_(&skeleton) {
  const std::vector<int> offsets = skeleton.ChannelOffsets();
  data_.resize(skeleton.bones.size());
  for (size_t i = 0; i < skeleton.bones.size(); ++i) {
    const Bone& bone = skeleton.bones[i];
    BoneData& d = data_[i];
    d.first_channel = offsets[i];
    if (i == 0) {
      // The root's rest orientation is given in its axis order.
      d.axis = AxisFrame(bone.axis_order, skeleton.root_orientation_deg);
    } else {
      d.axis = AxisFrame(bone.axis_order, bone.axis_deg);
      d.offset = bone.length * bone.direction;
    }
    d.axis_inverse = d.axis.transpose();
    for (size_t k = 0; k < bone.dofs.size(); ++k) {
      const int channel = offsets[i] + static_cast<int>(k);
      switch (bone.dofs[k]) {
        case Dof::kTx:
        case Dof::kTy:
        case Dof::kTz:
          d.translation_channels[static_cast<int>(bone.dofs[k])] = channel;
          break;
        case Dof::kRx:
        case Dof::kRy:
        case Dof::kRz:
          if (d.num_rotations < 3) {
            d.rotation_axes[d.num_rotations] = static_cast<int>(bone.dofs[k]) - 3;
            d.rotation_channels[d.num_rotations] = channel;
            ++d.num_rotations;
          }
          break;
      }
    }
  }
  // Depth-first from the root: parents before children.
  std::vector<int> stack = {0};
  while (!stack.empty()) {
    const int b = stack.back();
    stack.pop_back();
    order_.push_back(b);
    const std::vector<int>& children = skeleton.bones[b].children;
    for (auto it = children.rbegin(); it != children.rend(); ++it) stack.push_back(*it);
  }
}

void Kinematics::Compute(const double* channels, Pose* pose) const {
  const size_t n = data_.size();
  pose->start.resize(n);
  pose->end.resize(n);
  pose->world.resize(n);
  pose->local.resize(n);
  for (int b : order_) {
    const BoneData& d = data_[b];
    double deg[3];
    for (int k = 0; k < d.num_rotations; ++k) deg[k] = channels[d.rotation_channels[k]];
    const Eigen::Matrix3d m = EulerRotation(d.rotation_axes, deg, d.num_rotations);
    if (b == 0) {
      Eigen::Vector3d p = skeleton_->root_position;
      for (int a = 0; a < 3; ++a) {
        if (d.translation_channels[a] >= 0) p[a] += channels[d.translation_channels[a]];
      }
      pose->local[0] = m * d.axis;
      pose->world[0] = pose->local[0];
      pose->start[0] = p;
      pose->end[0] = p;
      continue;
    }
    const int parent = skeleton_->bones[b].parent;
    pose->local[b] = d.axis * m * d.axis_inverse;
    pose->world[b] = pose->world[parent] * pose->local[b];
    pose->start[b] = pose->end[parent];
    pose->end[b] = pose->start[b] + pose->world[b] * d.offset;
  }
}

}  // namespace tdbn::mocap
