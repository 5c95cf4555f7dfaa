// Pictures through gnuplot: a plot is written as a data file and a script into the output
// directory (so it can be re-rendered or tweaked by hand), then rendered to PNG.
#ifndef TDBN_TOOLS_EXPERIMENTS_PLOT_H_
#define TDBN_TOOLS_EXPERIMENTS_PLOT_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace tdbn::experiments {

// One legend entry: one or more curves drawn alike (e.g. 100 trajectories). Each curve's columns
// are x, y (and z for 3-D plots).
struct Series {
  std::string title;
  std::vector<Eigen::MatrixXd> curves;
  std::string style = "lines";  // gnuplot "with" clause: lines, points, linespoints
  std::string color;            // e.g. "#1f77b4"; empty = gnuplot's default cycle
  double line_width = 1.5;
  int point_type = 7;
  double point_size = 0.6;
  bool on_y2 = false;  // plot against the right-hand axis
};

Series Lines(std::string title, std::vector<Eigen::MatrixXd> curves, std::string color,
             double width = 1.5);
Series Points(std::string title, std::vector<Eigen::MatrixXd> curves, std::string color,
              double size = 0.6);

struct Plot {
  std::string title;
  std::string xlabel, ylabel, zlabel, y2label;
  bool three_d = false;
  std::vector<Series> series;
  std::vector<double> vertical_marks;  // x positions of dashed vertical lines (2-D only)
  std::vector<std::string> mark_labels;
  int width = 1000, height = 700;
};

// The gnuplot script that renders `stem`.dat to `stem`.png with `terminal` (pngcairo or png).
std::string GnuplotScript(const Plot& plot, const std::string& stem, const std::string& terminal);
// The data file: one gnuplot index block per curve, in series order.
std::string GnuplotData(const Plot& plot);

// The PNG terminal this machine's gnuplot has ("pngcairo", else "png"), or "" without gnuplot.
std::string DetectTerminal();

// Writes DIR/stem.dat and DIR/stem.gp and, if `terminal` is not empty, runs gnuplot to make
// DIR/stem.png. FAILED_PRECONDITION if gnuplot fails or makes no PNG.
absl::Status RenderPlot(const Plot& plot, const std::string& dir, const std::string& stem,
                        const std::string& terminal);

}  // namespace tdbn::experiments

#endif  // TDBN_TOOLS_EXPERIMENTS_PLOT_H_
