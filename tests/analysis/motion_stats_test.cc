#include "core/analysis/motion_stats.h"

#include <gtest/gtest.h>

namespace tdbn::analysis {
namespace {

TEST(MotionStatsTest, CubicHasConstantJerk) {
  // x = t³ has third difference 6 everywhere; y = 2t (linear) has 0.
  Eigen::MatrixXd m(20, 2);
  for (int t = 0; t < 20; ++t) m.row(t) << double(t) * t * t, 2.0 * t;
  EXPECT_NEAR(MeanAbsoluteJerk(m), 3.0, 1e-9);  // mean of 6 and 0
  EXPECT_EQ(MeanAbsoluteJerk(m.topRows(3)), 0);
}

TEST(MotionStatsTest, RangesAndJumps) {
  Eigen::MatrixXd m(5, 2);
  m << 0, 10, 1, 10, 5, 10, 4, 12, -1, 12;
  const ChannelRanges r = JointRanges(m);
  EXPECT_EQ(r.min(0), -1);
  EXPECT_EQ(r.max(0), 5);
  EXPECT_EQ(r.span()(1), 2);
  Eigen::Index channel = -1;
  EXPECT_EQ(MaxFrameJump(m, &channel), 5);  // 4 -> -1
  EXPECT_EQ(channel, 0);
  EXPECT_EQ(MaxFrameJumpPerChannel(m)(1), 2);
}

TEST(MotionStatsTest, FixedPointHasNoMotion) {
  EXPECT_EQ(RmsFrameMotion(Eigen::MatrixXd::Constant(10, 3, 7)), 0);
  Eigen::MatrixXd steps(3, 2);
  steps << 0, 0, 3, 4, 3, 4;  // one step of length 5, one of 0
  EXPECT_NEAR(RmsFrameMotion(steps), std::sqrt(12.5), 1e-12);
}

}  // namespace
}  // namespace tdbn::analysis
