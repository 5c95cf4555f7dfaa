#include "core/analysis/pca.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace tdbn::analysis {
namespace {

// An ellipse with semi-axes 3 and 1, rotated by 30° in the x-y plane, embedded in 4-D with an
// offset. Uniform angles: the variance along a semi-axis a is a²/2.
Eigen::MatrixXd RotatedEllipse(int n) {
  const double rot = std::numbers::pi / 6;
  Eigen::MatrixXd rows(n, 4);
  for (int i = 0; i < n; ++i) {
    const double t = 2 * std::numbers::pi * i / n;
    const double u = 3 * std::cos(t), v = std::sin(t);
    rows.row(i) << 5 + u * std::cos(rot) - v * std::sin(rot),
        -2 + u * std::sin(rot) + v * std::cos(rot), 7, 0;
  }
  return rows;
}

TEST(PcaTest, RecoversEllipseAxesAndVariances) {
  const Eigen::MatrixXd rows = RotatedEllipse(400);
  auto pca = FitPca(rows, 2);
  ASSERT_TRUE(pca.ok()) << pca.status();
  EXPECT_NEAR(pca->mean(0), 5, 1e-9);
  EXPECT_NEAR(pca->mean(1), -2, 1e-9);
  const double n = 400;
  EXPECT_NEAR(pca->variance(0), 4.5 * n / (n - 1), 1e-9);
  EXPECT_NEAR(pca->variance(1), 0.5 * n / (n - 1), 1e-9);
  // First component along the 30° major axis (sign: largest entry positive).
  EXPECT_NEAR(pca->components(0, 0), std::cos(std::numbers::pi / 6), 1e-9);
  EXPECT_NEAR(pca->components(1, 0), 0.5, 1e-9);
  EXPECT_NEAR(std::abs(pca->components.col(0).dot(pca->components.col(1))), 0, 1e-12);
  // Projecting gives back the unrotated ellipse: u in [-3, 3], v in [-1, 1].
  const Eigen::MatrixXd p = pca->Project(rows);
  EXPECT_NEAR(p.col(0).maxCoeff(), 3, 1e-9);
  EXPECT_NEAR(p.col(1).cwiseAbs().maxCoeff(), 1, 1e-3);
}

TEST(PcaTest, RejectsBadInput) {
  EXPECT_FALSE(FitPca(Eigen::MatrixXd::Ones(1, 3), 1).ok());
  EXPECT_FALSE(FitPca(RotatedEllipse(10), 0).ok());
  EXPECT_FALSE(FitPca(RotatedEllipse(10), 5).ok());
  Eigen::MatrixXd bad = RotatedEllipse(10);
  bad(3, 1) = std::nan("");
  EXPECT_FALSE(FitPca(bad, 2).ok());
}

}  // namespace
}  // namespace tdbn::analysis
