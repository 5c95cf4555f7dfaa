// A captured or generated motion: one row of channel values per frame, in the skeleton's canonical
// channel order (Skeleton::Channels()), angles in degrees, lengths in ASF units.
#ifndef TDBN_CORE_MOCAP_MOTION_H_
#define TDBN_CORE_MOCAP_MOTION_H_

#include <Eigen/Core>

namespace tdbn::mocap {

using FrameMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Motion {
  double fps = 120.0;  // CMU captures at 120 fps; AMC files do not store it
  FrameMatrix frames;  // num_frames x Skeleton::NumChannels()

  int num_frames() const { return static_cast<int>(frames.rows()); }
};

}  // namespace tdbn::mocap

#endif  // TDBN_CORE_MOCAP_MOTION_H_
