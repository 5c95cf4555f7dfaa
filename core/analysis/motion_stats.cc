#include "core/analysis/motion_stats.h"

#include <cmath>

namespace tdbn::analysis {

ChannelRanges JointRanges(const Eigen::Ref<const Eigen::MatrixXd>& frames) {
  ChannelRanges r;
  if (frames.rows() == 0) {
    r.min = r.max = Eigen::VectorXd::Zero(frames.cols());
    return r;
  }
  r.min = frames.colwise().minCoeff().transpose();
  r.max = frames.colwise().maxCoeff().transpose();
  return r;
}

double MeanAbsoluteJerk(const Eigen::Ref<const Eigen::MatrixXd>& frames) {
  const Eigen::Index n = frames.rows() - 3;
  if (n < 1 || frames.cols() == 0) return 0;
  const Eigen::MatrixXd jerk = frames.bottomRows(n) - 3 * frames.middleRows(2, n) +
                               3 * frames.middleRows(1, n) - frames.topRows(n);
  return jerk.cwiseAbs().mean();
}

Eigen::VectorXd MaxFrameJumpPerChannel(const Eigen::Ref<const Eigen::MatrixXd>& frames) {
  if (frames.rows() < 2) return Eigen::VectorXd::Zero(frames.cols());
  const Eigen::Index n = frames.rows() - 1;
  return (frames.bottomRows(n) - frames.topRows(n)).cwiseAbs().colwise().maxCoeff().transpose();
}

double MaxFrameJump(const Eigen::Ref<const Eigen::MatrixXd>& frames, Eigen::Index* channel) {
  const Eigen::VectorXd per_channel = MaxFrameJumpPerChannel(frames);
  Eigen::Index best = 0;
  const double value = per_channel.size() > 0 ? per_channel.maxCoeff(&best) : 0.0;
  if (channel != nullptr) *channel = best;
  return value;
}

double RmsFrameMotion(const Eigen::Ref<const Eigen::MatrixXd>& frames) {
  if (frames.rows() < 2) return 0;
  const Eigen::Index n = frames.rows() - 1;
  return std::sqrt((frames.bottomRows(n) - frames.topRows(n)).rowwise().squaredNorm().mean());
}

}  // namespace tdbn::analysis
