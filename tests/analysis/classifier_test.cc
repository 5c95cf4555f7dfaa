#include "core/analysis/classifier.h"

#include <gtest/gtest.h>

namespace tdbn::analysis {
namespace {

TEST(NearestCentroidTest, SeparatesClustersAndScalesFeatures) {
  // Feature 0 separates the classes by 1 unit with tiny spread; feature 1 is large noise.
  Eigen::MatrixXd rows(8, 2);
  rows << 0, 100, 0.01, -100, -0.01, 50, 0, -50,  // class 0
      1, 100, 1.01, -100, 0.99, 50, 1, -50;       // class 1
  const std::vector<int> labels = {0, 0, 0, 0, 1, 1, 1, 1};
  auto c = NearestCentroid::Fit(rows, labels, 2);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->Accuracy(rows, labels), 1.0);
  // Unscaled, (0.9, -90) is nearer class 0's centroid (0, 0)? Both centroids have y = 0; scaled
  // distances must follow feature 0.
  EXPECT_EQ(c->Classify(Eigen::Vector2d(0.9, -90)), 1);
  EXPECT_EQ(c->Classify(Eigen::Vector2d(0.1, 90)), 0);
}

TEST(NearestCentroidTest, RejectsBadInput) {
  Eigen::MatrixXd rows = Eigen::MatrixXd::Zero(3, 2);
  EXPECT_FALSE(NearestCentroid::Fit(rows, {0, 1}, 2).ok());
  EXPECT_FALSE(NearestCentroid::Fit(rows, {0, 0, 0}, 2).ok());  // class 1 empty
  EXPECT_FALSE(NearestCentroid::Fit(rows, {0, 3, 1}, 2).ok());
}

}  // namespace
}  // namespace tdbn::analysis
