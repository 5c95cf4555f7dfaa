// Turning streamed frames into files: the model's skeleton as a mocap::Skeleton, each frame as the
// skeleton's full canonical channel vector (for BVH), and a CSV table of frames. Pure functions
// over the wire types; writing is atomic (core/util/file.h).
#ifndef TDBN_CLIENT_FRAME_EXPORT_H_
#define TDBN_CLIENT_FRAME_EXPORT_H_

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/mocap/motion.h"
#include "core/mocap/skeleton.h"
#include "tdbn/v1/motion_service.pb.h"

namespace tdbn::client {

// INVALID_ARGUMENT when the message is not a usable skeleton (no bones, bad parent indices,
// unspecified dofs, non-finite numbers).
absl::StatusOr<mocap::Skeleton> SkeletonFromProto(const v1::Skeleton& proto);

// Maps a frame (joint angles in ModelInfo.joint_channels order + optional root motion) onto the
// skeleton's canonical channels: root translation from Frame.root (or the rest position), every
// other channel from its joint angle. For root-motion models the root's rotation channels arrive
// relative to the heading; the heading (yaw about +y) is composed back in, and the result
// decomposed in the root's dof order, continuous from frame to frame.
class ChannelMapper {
 public:
  static absl::StatusOr<ChannelMapper> Create(const v1::ModelInfo& model);

  const mocap::Skeleton& skeleton() const { return skeleton_; }
  int num_channels() const { return static_cast<int>(source_.size()); }
  // INVALID_ARGUMENT if the frame has the wrong number of joint angles.
  absl::Status ToChannels(const v1::Frame& frame, double* channels);

 private:
  mocap::Skeleton skeleton_;
  bool root_motion_ = false;
  int num_joint_angles_ = 0;
  // Per canonical channel: index into joint_angles_deg, or -1 - (0, 1, 2) for root tx, ty, tz.
  std::vector<int> source_;
  std::array<int, 3> root_rotation_channels_ = {-1, -1, -1};  // canonical indices, dof order
  std::array<int, 3> root_rotation_axes_ = {0, 1, 2};
  std::optional<std::array<double, 3>> previous_root_;
};

// Every frame mapped: num_frames x num_channels, at `fps`.
absl::StatusOr<mocap::Motion> FramesToMotion(const v1::ModelInfo& model,
                                             const std::vector<v1::Frame>& frames);

// Header "index,time_s,control,<joint channel names>[,root.x,root.y,root.z,root.heading_deg]",
// one row per frame; time_s = timestamp_ns / 1e9; control in ControlSpec syntax.
std::string FormatFramesCsv(const v1::ModelInfo& model, const std::vector<v1::Frame>& frames);

// BVH scale for a CMU ASF (length_unit = inches per unit... applied as in mocap::BvhWriteOptions):
// centimetres, so Blender imports a human-sized rig.
double BvhScaleCentimetres(const mocap::Skeleton& skeleton);

}  // namespace tdbn::client

#endif  // TDBN_CLIENT_FRAME_EXPORT_H_
