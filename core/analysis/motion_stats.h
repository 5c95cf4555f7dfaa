// Per-channel statistics of motion (rows = frames, columns = joint angles in degrees): ranges,
// smoothness (jerk), and the size of frame-to-frame changes, for comparing generated to real
// motion.
#ifndef TDBN_CORE_ANALYSIS_MOTION_STATS_H_
#define TDBN_CORE_ANALYSIS_MOTION_STATS_H_

#include <Eigen/Core>

namespace tdbn::analysis {

struct ChannelRanges {
  Eigen::VectorXd min;
  Eigen::VectorXd max;
  Eigen::VectorXd span() const { return max - min; }
};
ChannelRanges JointRanges(const Eigen::Ref<const Eigen::MatrixXd>& frames);

// Mean over channels and frames of |x[t+3] - 3x[t+2] + 3x[t+1] - x[t]| (units per frame³).
// 0 for fewer than 4 frames.
double MeanAbsoluteJerk(const Eigen::Ref<const Eigen::MatrixXd>& frames);

// Largest |x[t+1] - x[t]| of any channel at any frame; 0 for fewer than 2 frames.
// `channel` (optional) receives the channel where it happens.
double MaxFrameJump(const Eigen::Ref<const Eigen::MatrixXd>& frames,
                    Eigen::Index* channel = nullptr);

// Per-channel largest |x[t+1] - x[t]|.
Eigen::VectorXd MaxFrameJumpPerChannel(const Eigen::Ref<const Eigen::MatrixXd>& frames);

// Root mean square over frames of the Euclidean norm of x[t+1] - x[t]: how much the motion moves
// per frame (near 0 at a fixed point). 0 for fewer than 2 frames.
double RmsFrameMotion(const Eigen::Ref<const Eigen::MatrixXd>& frames);

}  // namespace tdbn::analysis

#endif  // TDBN_CORE_ANALYSIS_MOTION_STATS_H_
