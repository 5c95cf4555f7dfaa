// Forward kinematics of an ASF skeleton for one frame of AMC channel values (ASF/AMC conventions):
// world start/end of every bone, its world rotation and its local (parent-relative) rotation.
#ifndef TDBN_CORE_MOCAP_FK_H_
#define TDBN_CORE_MOCAP_FK_H_

#include <Eigen/Core>
#include <vector>

#include "core/mocap/skeleton.h"

namespace tdbn::mocap {

// World pose of every bone (indexed like Skeleton::bones), in ASF length units (unscaled).
struct Pose {
  std::vector<Eigen::Vector3d> start;  // bone start = parent's end (root: its position)
  std::vector<Eigen::Vector3d> end;    // start + length * world * direction
  std::vector<Eigen::Matrix3d> world;  // W_i = W_parent * local_i
  std::vector<Eigen::Matrix3d> local;  // C * M(dofs) * C^-1 (root: its world rotation)
};

// Precomputes each bone's axis frame C (from `axis`, order "XYZ" = Rz*Ry*Rx) once; Compute() then
// allocates nothing after the first call on a Pose.
//   bone:  local = C * M * C^-1, M = R(last dof) * ... * R(first dof) (dofs rx ry rz: Rz*Ry*Rx)
//   root:  world = M(root rotation dofs, root order) * R(root orientation, root axis order),
//          start = root position + (tx, ty, tz)
// Translation dofs of non-root bones are ignored (CMU skeletons have none).
class Kinematics {
 public:
  explicit Kinematics(const Skeleton& skeleton);

  // `channels`: one frame in Skeleton::Channels() order (NumChannels() values).
  void Compute(const double* channels, Pose* pose) const;

  const Skeleton& skeleton() const { return *skeleton_; }
  // Parents before children.
  const std::vector<int>& order() const { return order_; }

 private:
  struct BoneData {
    Eigen::Matrix3d axis = Eigen::Matrix3d::Identity();  // C
    Eigen::Matrix3d axis_inverse = Eigen::Matrix3d::Identity();
    Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // length * direction
    int first_channel = 0;
    int rotation_axes[3] = {0, 0, 0};
    int rotation_channels[3] = {0, 0, 0};
    int num_rotations = 0;
    int translation_channels[3] = {-1, -1, -1};  // root only
  };
  const Skeleton* skeleton_;
  std::vector<BoneData> data_;
  std::vector<int> order_;
};

}  // namespace tdbn::mocap

#endif  // TDBN_CORE_MOCAP_FK_H_
