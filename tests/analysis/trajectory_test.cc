#include "core/analysis/trajectory.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace tdbn::analysis {
namespace {

Eigen::MatrixXd Square() {
  Eigen::MatrixXd sq(4, 2);
  sq << 0, 0, 1, 0, 1, 1, 0, 1;
  return sq;
}

TEST(TrajectoryTest, DistanceToClosedSquare) {
  const Eigen::MatrixXd sq = Square();
  EXPECT_NEAR(DistanceToClosedPolyline(Eigen::Vector2d(0.5, 0.5), sq), 0.5, 1e-12);
  EXPECT_NEAR(DistanceToClosedPolyline(Eigen::Vector2d(0.5, -2), sq), 2, 1e-12);
  EXPECT_NEAR(DistanceToClosedPolyline(Eigen::Vector2d(-3, 0.5), sq), 3, 1e-12);  // closing edge
  EXPECT_NEAR(DistanceToClosedPolyline(Eigen::Vector2d(2, 2), sq), std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(DistanceToClosedPolyline(Eigen::Vector2d(1, 0.3), sq), 0, 1e-12);
}

TEST(TrajectoryTest, Diameter) { EXPECT_NEAR(Diameter(Square()), std::sqrt(2.0), 1e-12); }

TEST(TrajectoryTest, AverageCycleOfNoisyCircle) {
  const double period = 44;
  Eigen::MatrixXd traj(441, 2);  // 10 full cycles
  for (int t = 0; t < 441; ++t) {
    const double a = 2 * std::numbers::pi * t / period;
    // A radial offset alternating from cycle to cycle cancels in the average of 10 cycles.
    const double jitter = (t / 44) % 2 ? 0.1 : -0.1;
    traj.row(t) << (2 + jitter) * std::cos(a), (2 + jitter) * std::sin(a);
  }
  auto loop = AverageCycle(traj, period, 40);
  ASSERT_TRUE(loop.ok()) << loop.status();
  ASSERT_EQ(loop->rows(), 40);
  for (int s = 0; s < 40; ++s) {
    EXPECT_NEAR(loop->row(s).norm(), 2, 0.01) << s;
  }
  EXPECT_NEAR(Diameter(*loop), 4, 0.05);
  EXPECT_FALSE(AverageCycle(traj.topRows(30), period, 40).ok());
}

}  // namespace
}  // namespace tdbn::analysis
