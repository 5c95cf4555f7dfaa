#include "core/mocap/text_reader.h"

#include <cmath>
#include <string>

#include "gtest/gtest.h"

namespace tdbn::mocap {
namespace {

TEST(ParseNumberTest, OneSignAtMost) {
  double v = 0;
  EXPECT_TRUE(ParseNumber("+5", &v));
  EXPECT_EQ(v, 5);
  EXPECT_TRUE(ParseNumber("-5", &v));
  EXPECT_EQ(v, -5);
  EXPECT_TRUE(ParseNumber("+.5", &v));
  EXPECT_EQ(v, 0.5);
  v = 7;
  EXPECT_FALSE(ParseNumber("+-5", &v));
  EXPECT_FALSE(ParseNumber("++5", &v));
  EXPECT_FALSE(ParseNumber("-+5", &v));
  EXPECT_FALSE(ParseNumber("+", &v));
  EXPECT_FALSE(ParseNumber("", &v));
  EXPECT_EQ(v, 7);

  long n = 0;
  EXPECT_TRUE(ParseInt("+5", -10, 10, &n));
  EXPECT_EQ(n, 5);
  EXPECT_TRUE(ParseInt("-5", -10, 10, &n));
  EXPECT_EQ(n, -5);
  n = 7;
  EXPECT_FALSE(ParseInt("+-5", -10, 10, &n));
  EXPECT_FALSE(ParseInt("++5", -10, 10, &n));
  EXPECT_FALSE(ParseInt("+", -10, 10, &n));
  EXPECT_EQ(n, 7);
}

TEST(ParseNumberTest, BelowTheSmallestDoubleIsZeroAboveTheLimitIsRefused) {
  double v = 7;
  EXPECT_TRUE(ParseNumber("1e-400", &v));
  EXPECT_EQ(v, 0);
  v = 7;
  EXPECT_TRUE(ParseNumber("-2.5E-400", &v));
  EXPECT_EQ(v, 0);
  EXPECT_TRUE(std::signbit(v));
  v = 7;
  EXPECT_TRUE(ParseNumber("0." + std::string(400, '0') + "1", &v));
  EXPECT_EQ(v, 0);
  v = 7;
  EXPECT_TRUE(ParseNumber("1000e-99999999999999999999999", &v));
  EXPECT_EQ(v, 0);
  v = 7;
  EXPECT_TRUE(ParseNumber("+1" + std::string(400, '0') + "e-9999", &v));
  EXPECT_EQ(v, 0);
  EXPECT_TRUE(ParseNumber("4.9e-324", &v));  // the smallest subnormal
  EXPECT_GT(v, 0);

  v = 7;
  EXPECT_FALSE(ParseNumber("1e400", &v));
  EXPECT_FALSE(ParseNumber("-1e400", &v));
  EXPECT_FALSE(ParseNumber("0.001e99999999999999999999999", &v));
  EXPECT_FALSE(ParseNumber("1" + std::string(400, '0'), &v));
  EXPECT_FALSE(ParseNumber("0.0001e412", &v));
  EXPECT_FALSE(ParseNumber("1e-400x", &v));
  EXPECT_FALSE(ParseNumber("1e8", &v));
  EXPECT_EQ(v, 7);
}

}  // namespace
}  // namespace tdbn::mocap
