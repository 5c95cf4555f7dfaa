#include "tools/experiments/plot.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "core/util/file.h"

namespace tdbn::experiments {
namespace {

using ::testing::HasSubstr;

Plot TwoSeries() {
  Plot p;
  p.title = "Leg \"sync\"";
  p.xlabel = "frame";
  p.ylabel = "degrees";
  Eigen::MatrixXd a(3, 2), b(2, 2);
  a << 0, 1, 1, 2, 2, 3;
  b << 0, -1, 1, -2;
  p.series.push_back(Lines("walks", {a, b}, "#ff0000", 2));
  p.series.push_back(Points("ends", {b}, ""));
  p.vertical_marks = {100};
  p.mark_labels = {"perturbation"};
  return p;
}

TEST(PlotTest, DataHasOneBlockPerCurve) {
  const std::string data = GnuplotData(TwoSeries());
  EXPECT_THAT(data, HasSubstr("# block 2: ends"));
  EXPECT_THAT(data, HasSubstr("2 3\n"));
  EXPECT_EQ(std::count(data.begin(), data.end(), '#'), 3);
}

TEST(PlotTest, ScriptTitlesOnlyFirstCurveOfASeries) {
  const std::string script = GnuplotScript(TwoSeries(), "leg", "pngcairo");
  EXPECT_THAT(script, HasSubstr("set terminal pngcairo"));
  EXPECT_THAT(script, HasSubstr("set output \"leg.png\""));
  EXPECT_THAT(script, HasSubstr("set title \"Leg \\\"sync\\\"\""));
  EXPECT_THAT(script,
              HasSubstr("index 0 using 1:2 with lines lw 2 lc rgb \"#ff0000\" title \"walks\""));
  EXPECT_THAT(script, HasSubstr("index 1 using 1:2 with lines lw 2 lc rgb \"#ff0000\" notitle"));
  EXPECT_THAT(script, HasSubstr("index 2 using 1:2 with points"));
  EXPECT_THAT(script, HasSubstr("set arrow from 100"));
  EXPECT_THAT(script, HasSubstr("set label \"perturbation\""));
}

TEST(PlotTest, MarkLabelsNearTheRightEdgeGoLeftOfTheirLine) {
  Plot p = TwoSeries();  // x from 0 to 2
  p.vertical_marks = {0.2, 1.9};
  p.mark_labels = {"early", "late"};
  const std::string script = GnuplotScript(p, "marks", "pngcairo");
  EXPECT_THAT(script, HasSubstr("set label \"early\" at 0.2, graph 0.97 offset 0.5,0 left"));
  EXPECT_THAT(script, HasSubstr("set label \"late\" at 1.9, graph 0.92 offset -0.5,0 right"));
}

TEST(PlotTest, LabelsOfCloseMarksGoOnTheirOuterSides) {
  Plot p = TwoSeries();             // x from 0 to 2
  p.vertical_marks = {1.64, 1.42};  // the hysteresis picture's two switch points
  p.mark_labels = {"mean walk->run", "mean run->walk"};
  const std::string script = GnuplotScript(p, "marks", "pngcairo");
  EXPECT_THAT(script,
              HasSubstr("set label \"mean walk->run\" at 1.64, graph 0.97 offset 0.5,0 left"));
  EXPECT_THAT(script,
              HasSubstr("set label \"mean run->walk\" at 1.42, graph 0.92 offset -0.5,0 right"));
  // Next to the left edge there is no room on the left, whatever the neighbour.
  p.vertical_marks = {0.05, 0.15};
  p.mark_labels = {"run (0.4 s)", "run (1 s)"};
  const std::string edge = GnuplotScript(p, "marks", "pngcairo");
  EXPECT_THAT(edge, HasSubstr("set label \"run (0.4 s)\" at 0.05, graph 0.97 offset 0.5,0 left"));
  EXPECT_THAT(edge, HasSubstr("set label \"run (1 s)\" at 0.15, graph 0.92 offset 0.5,0 left"));
}

TEST(PlotTest, ALegendOfLongTitlesWidensThePictureNotSqueezesThePlot) {
  Plot p = TwoSeries();
  EXPECT_THAT(GnuplotScript(p, "key", "pngcairo"), HasSubstr("size 1000,700"));
  p.series[1].title = "sooner: run after 0.1 / 0.2 / 0.3 s (not judged)";  // 48 characters
  EXPECT_THAT(GnuplotScript(p, "key", "pngcairo"), HasSubstr("size 1192,700"));
}

TEST(PlotTest, RendersPngWhenGnuplotIsInstalled) {
  const std::string terminal = DetectTerminal();
  if (terminal.empty()) GTEST_SKIP() << "gnuplot not installed (scripts/install-deps.sh)";
  const std::string dir = (std::filesystem::temp_directory_path() / "tdbn_plot_test").string();
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(RenderPlot(TwoSeries(), dir, "two", terminal).ok());
  auto png = util::ReadFile(dir + "/two.png");
  ASSERT_TRUE(png.ok());
  EXPECT_EQ(png->substr(1, 3), "PNG");
  EXPECT_TRUE(std::filesystem::exists(dir + "/two.gp"));
  // A broken script is reported, not ignored.
  Plot bad = TwoSeries();
  bad.series[0].style = "no_such_style";
  EXPECT_FALSE(RenderPlot(bad, dir, "bad", terminal).ok());
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace tdbn::experiments
