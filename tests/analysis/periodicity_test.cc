#include "core/analysis/periodicity.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace tdbn::analysis {
namespace {

Eigen::VectorXd Sine(int n, double period, double shift_frames = 0, double offset = 0) {
  Eigen::VectorXd s(n);
  for (int t = 0; t < n; ++t) {
    s(t) = offset + 20 * std::sin(2 * std::numbers::pi * (t - shift_frames) / period);
  }
  return s;
}

TEST(DominantPeriodTest, SineOfPeriod44) {
  auto p = DominantPeriod(Sine(400, 44, 0, 30), 10, 80);
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_NEAR(p->period, 44, 0.2);
  EXPECT_GT(p->strength, 0.95);
}

TEST(DominantPeriodTest, SubFramePeriod) {
  auto p = DominantPeriod(Sine(400, 33.5), 10, 80);
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_NEAR(p->period, 33.5, 0.2);
}

TEST(DominantPeriodTest, FundamentalBeatsHarmonic) {
  // A gait-like signal: fundamental 44 plus a weaker second harmonic.
  Eigen::VectorXd s = Sine(400, 44) + 0.4 * Sine(400, 22);
  auto p = DominantPeriod(s, 10, 80);
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_NEAR(p->period, 44, 0.3);
}

TEST(DominantPeriodTest, RejectsBadInput) {
  EXPECT_FALSE(DominantPeriod(Sine(100, 44), 10, 80).ok());  // too short
  EXPECT_FALSE(DominantPeriod(Sine(400, 44), 0, 80).ok());   // bad range
  EXPECT_FALSE(DominantPeriod(Eigen::VectorXd::Constant(400, 3), 10, 80).ok());
  Eigen::VectorXd s = Sine(400, 44);
  s(7) = INFINITY;
  EXPECT_FALSE(DominantPeriod(s, 10, 80).ok());
}

TEST(PhaseDifferenceTest, ShiftedSines) {
  const Eigen::VectorXd a = Sine(200, 44);
  for (double shift : {0.0, 5.0, 11.0, 22.0, 30.5}) {
    auto phase = PhaseDifference(a, Sine(200, 44, shift), 44);
    ASSERT_TRUE(phase.ok()) << phase.status();
    EXPECT_LT(CircularDistance(*phase, shift / 44), 0.01) << "shift " << shift << " got " << *phase;
  }
}

TEST(PhaseDifferenceTest, AntiPhaseIsHalf) {
  auto phase = PhaseDifference(Sine(200, 44), -Sine(200, 44), 44);
  ASSERT_TRUE(phase.ok());
  EXPECT_LT(CircularDistance(*phase, 0.5), 0.01);
}

TEST(PhaseDifferenceTest, RejectsMismatchedOrShort) {
  EXPECT_FALSE(PhaseDifference(Sine(200, 44), Sine(199, 44), 44).ok());
  EXPECT_FALSE(PhaseDifference(Sine(40, 44), Sine(40, 44), 44).ok());
  EXPECT_FALSE(PhaseDifference(Sine(200, 44), Sine(200, 44), 0).ok());
}

TEST(CircularDistanceTest, Wraps) {
  EXPECT_NEAR(CircularDistance(0.95, 0.05), 0.1, 1e-12);
  EXPECT_NEAR(CircularDistance(0.2, 0.7), 0.5, 1e-12);
  EXPECT_NEAR(CircularDistance(0.3, 0.3), 0, 1e-12);
}

}  // namespace
}  // namespace tdbn::analysis
