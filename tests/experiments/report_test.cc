#include "tools/experiments/report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

// GCC 12 reports a false -Wrestrict inside std::string at -O3 (GCC bug 105329).
#pragma GCC diagnostic ignored "-Wrestrict"

namespace tdbn::experiments {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

CheckResult Check(double value, const char* cmp, double threshold) {
  CheckResult c;
  c.name = "x";
  c.measure = "m";
  c.value = value;
  c.comparison = cmp;
  c.threshold = threshold;
  Judge(&c);
  return c;
}

TEST(ReportTest, JudgeComparisons) {
  EXPECT_TRUE(Check(0.9, ">=", 0.9).passed);
  EXPECT_FALSE(Check(0.89, ">=", 0.9).passed);
  EXPECT_TRUE(Check(20, "<=", 20).passed);
  EXPECT_FALSE(Check(21, "<=", 20).passed);
  EXPECT_FALSE(Check(0, ">", 0).passed);
  EXPECT_FALSE(Check(NAN, "<=", 20).passed);
  EXPECT_FALSE(Check(INFINITY, "<=", 20).passed);
  EXPECT_TRUE(Check(5, "", 0).passed);  // informational
}

TEST(ReportTest, ConditionsAndErrorsFail) {
  CheckResult c = Check(1, ">=", 0.5);
  c.conditions.push_back({"all reach running", false});
  Judge(&c);
  EXPECT_FALSE(c.passed);
  EXPECT_THAT(FormatTable({c}), HasSubstr("unmet: all reach running"));
  CheckResult e = Check(1, ">=", 0.5);
  e.error = "model has no 'bend' control";
  Judge(&e);
  EXPECT_FALSE(e.passed);
  EXPECT_THAT(FormatTable({e}), HasSubstr("ERROR"));
}

TEST(ReportTest, TableHasOneRowPerCheck) {
  const std::string table = FormatTable({Check(0.95, ">=", 0.9), Check(30, "<=", 20)});
  EXPECT_THAT(table, HasSubstr("PASS"));
  EXPECT_THAT(table, HasSubstr("FAIL"));
  EXPECT_EQ(std::count(table.begin(), table.end(), '\n'), 3);  // header + 2
}

TEST(ReportTest, JsonEscapesAndWritesNullForNonFinite) {
  CheckResult c = Check(NAN, "<=", 20);
  c.name = std::string("quote") + '"' + "back" + '\\' + "slash" + '\n' + "nl";
  c.details = {{"inf", INFINITY}, {"ok", 1.5}};
  const std::string json = SummaryJson({c}, "m.tdbn", true, 7, {{"control_prior", 6}, {"x", NAN}});
  EXPECT_THAT(json, HasSubstr("\"quote\\\"back\\\\slash\\nnl\""));
  EXPECT_THAT(json, HasSubstr("\"value\": null"));
  EXPECT_THAT(json, HasSubstr("\"inf\": null"));
  EXPECT_THAT(json, HasSubstr("\"ok\": 1.5"));
  EXPECT_THAT(json, HasSubstr("\"passed\": false"));
  EXPECT_THAT(json, HasSubstr("\"seed\": 7"));
  EXPECT_THAT(json, HasSubstr("\"quick\": true"));
  EXPECT_THAT(json, HasSubstr("\"generation\": {\"control_prior\": 6, \"x\": null}"));
  EXPECT_EQ(JsonEscape(std::string("\x01", 1)), "\\u0001");
}

TEST(ReportTest, JsonListsFurtherPicturesOnlyWhereThereAreSome) {
  CheckResult one = Check(1, ">=", 0.5), two = Check(1, ">=", 0.5);
  one.picture = "6_bend_interruption.png";
  two.picture = "6_bend_interruption.png";
  two.more_pictures = {"6_bend_pitch.png", "x\"y.png"};
  EXPECT_THAT(SummaryJson({one}, "m.tdbn", false, 1), Not(HasSubstr("more_pictures")));
  EXPECT_THAT(SummaryJson({two}, "m.tdbn", false, 1),
              HasSubstr("\"picture\": \"6_bend_interruption.png\", \"more_pictures\": "
                        "[\"6_bend_pitch.png\", \"x\\\"y.png\"]"));
}

}  // namespace
}  // namespace tdbn::experiments
