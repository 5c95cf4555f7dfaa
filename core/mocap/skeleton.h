// An articulated skeleton as an ASF file describes it: bones, their rest directions, axes, degrees
// of freedom and hierarchy. Value type; the single source of truth for channel order.
#ifndef TDBN_CORE_MOCAP_SKELETON_H_
#define TDBN_CORE_MOCAP_SKELETON_H_

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace tdbn::mocap {

// One degree of freedom of a bone, as named in ASF `dof` / root `order` lines.
enum class Dof { kTx, kTy, kTz, kRx, kRy, kRz };

std::string_view DofName(Dof dof);  // "tx" ... "rz"
bool IsRotation(Dof dof);

struct Bone {
  std::string name;
  int id = 0;                 // ASF `id` (0 for the root)
  Eigen::Vector3d direction;  // unit vector, world frame of the rest pose
  double length = 0;         // in ASF length units (after `:units length` scaling is *not* applied)
  Eigen::Vector3d axis_deg;  // ASF `axis` angles, degrees
  std::string axis_order;    // e.g. "XYZ": the local frame C = R(last) * ... * R(first)
  std::vector<Dof> dofs;     // in ASF order; this order is the AMC value order
  std::vector<std::pair<double, double>> limits;  // ASF `limits`, one per dof (may be empty)
  int parent = -1;                                // index into Skeleton::bones, -1 for the root
  std::vector<int> children;                      // indices into Skeleton::bones
};

// A channel is one value per frame: (bone index, dof).
struct Channel {
  int bone = 0;
  Dof dof = Dof::kRx;
  friend bool operator==(const Channel&, const Channel&) = default;
};

struct Skeleton {
  std::string name;
  double mass = 1.0;
  double length_unit = 1.0;  // ASF `:units length`
  bool degrees = true;       // ASF `:units angle deg|rad`
  // bones[0] is the root. Its `dofs` are the root `order` (e.g. TX TY TZ RX RY RZ), its axis the
  // root `axis` order with zero angles, and `root_position` / `root_orientation` its rest values.
  std::vector<Bone> bones;
  Eigen::Vector3d root_position = Eigen::Vector3d::Zero();
  Eigen::Vector3d root_orientation_deg = Eigen::Vector3d::Zero();

  // Index of the bone named `name`, or -1.
  int FindBone(std::string_view name) const;
  // Every channel in canonical order: bones in ASF order (root first), each bone's dofs in order.
  std::vector<Channel> Channels() const;
  int NumChannels() const;
  // Index of each bone's first channel in Channels() (bones without dofs get the next index).
  std::vector<int> ChannelOffsets() const;
};

}  // namespace tdbn::mocap

#endif  // TDBN_CORE_MOCAP_SKELETON_H_
