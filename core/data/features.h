// Channel values ↔ model features (unstandardised): the 59 joint angles and, in root-motion mode,
// the root's rotation relative to its heading plus 4 root-motion features.
#ifndef TDBN_CORE_DATA_FEATURES_H_
#define TDBN_CORE_DATA_FEATURES_H_

#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/data/layout.h"
#include "core/mocap/motion.h"
#include "core/mocap/skeleton.h"

namespace tdbn::data {

// Heading (degrees, about +y) of a root rotation: the yaw of the root's forward axis (+z in CMU
// skeletons) projected on the ground plane.
double HeadingDeg(const Eigen::Matrix3d& root_rotation);

// Features of every frame of `motion` (already at the model's rate). Root-motion mode, frame t:
// root rotation channels = R_rel = Ry(-heading_t) * R_root re-decomposed in the root's rotation
// order (continuous in time); forward/lateral velocity = the ground displacement from t-1 to t in
// the heading frame of t-1 (units per frame); heading rate = heading_t - heading_{t-1} (degrees per
// frame); height = root ty. Frame 0 repeats frame 1's rates. FeaturesToChannels inverts this.
absl::StatusOr<FeatureMatrix> MotionToFeatures(const mocap::Skeleton& skeleton,
                                               const ChannelLayout& layout,
                                               const mocap::Motion& motion);

// The root state *at* frame t of a motion in `skeleton`'s channel order, so that
// FeaturesToChannels on frames t+1, t+2, ... continues that motion's trajectory exactly.
RootState RootStateAt(const mocap::Skeleton& skeleton, const double* channels);

}  // namespace tdbn::data

#endif  // TDBN_CORE_DATA_FEATURES_H_
