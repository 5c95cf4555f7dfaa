#include "client/stats.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "gtest/gtest.h"

namespace tdbn::client {
namespace {

// Reference: the definition (closest ranks, linear interpolation) on a sorted copy.
double ReferencePercentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  double rank = p / 100 * (v.size() - 1);
  size_t lo = static_cast<size_t>(rank);
  size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] * (1 - (rank - lo)) + v[hi] * (rank - lo);
}

TEST(SamplesTest, EmptyIsZero) {
  Samples s;
  EXPECT_EQ(s.count(), 0);
  EXPECT_EQ(s.Percentile(50), 0);
  EXPECT_EQ(s.max(), 0);
  EXPECT_EQ(s.mean(), 0);
}

TEST(SamplesTest, MatchesDefinitionOnRandomData) {
  std::mt19937 rng(7);
  std::exponential_distribution<double> dist(0.2);
  std::vector<double> values;
  Samples s;
  for (int i = 0; i < 1001; ++i) {
    values.push_back(dist(rng));
    s.Add(values.back());
  }
  for (double p : {0.0, 1.0, 25.0, 50.0, 90.0, 99.0, 99.9, 100.0}) {
    EXPECT_DOUBLE_EQ(s.Percentile(p), ReferencePercentile(values, p)) << p;
  }
  EXPECT_DOUBLE_EQ(s.Percentile(0), *std::min_element(values.begin(), values.end()));
  EXPECT_DOUBLE_EQ(s.max(), *std::max_element(values.begin(), values.end()));
  double sum = 0;
  for (double v : values) sum += v;
  EXPECT_NEAR(s.mean(), sum / values.size(), 1e-9);
  // Percentiles are monotone in p.
  double previous = -1;
  for (double p = 0; p <= 100; p += 0.5) {
    EXPECT_GE(s.Percentile(p), previous);
    previous = s.Percentile(p);
  }
}

TEST(SamplesTest, InterpolatesBetweenRanks) {
  Samples s;
  for (double v : {4.0, 1.0, 3.0, 2.0}) s.Add(v);  // sorted: 1 2 3 4, ranks 0..3
  EXPECT_DOUBLE_EQ(s.Percentile(50), 2.5);
  EXPECT_DOUBLE_EQ(s.Percentile(100.0 / 3), 2.0);
  EXPECT_DOUBLE_EQ(s.Percentile(-5), 1.0);
  EXPECT_DOUBLE_EQ(s.Percentile(500), 4.0);
}

TEST(SamplesTest, MergeEqualsAddingEverything) {
  Samples a, b, all;
  for (int i = 0; i < 100; ++i) {
    double v = std::sin(i * 1.7) * 10;
    (i % 3 ? a : b).Add(v);
    all.Add(v);
  }
  a.Merge(b);
  EXPECT_EQ(a.count(), all.count());
  for (double p : {0.0, 50.0, 99.0, 100.0}) EXPECT_DOUBLE_EQ(a.Percentile(p), all.Percentile(p));
  EXPECT_NEAR(a.mean(), all.mean(), 1e-12);
  EXPECT_DOUBLE_EQ(a.max(), all.max());
  EXPECT_DOUBLE_EQ(a.min(), all.min());
}

}  // namespace
}  // namespace tdbn::client
