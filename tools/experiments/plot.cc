#include "tools/experiments/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/util/file.h"
#include "tools/experiments/report.h"

namespace tdbn::experiments {
namespace {

std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

// Single-quotes `s` for /bin/sh.
std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') {
      out += "'\\''";
    } else {
      out += c;
    }
  }
  return out + "'";
}

// Legend titles up to this long fit beside the plot at its default width; each character more
// widens the picture by about one character of the legend's font.
constexpr size_t kLongestTitleBeside = 24;
constexpr int kPixelsPerLegendChar = 8;

// Whether mark i's label is drawn on its line's left. Of two marks closer than a label's width,
// the left one's label goes left and the right one's right, so that each label sits by its own
// line; otherwise a label goes left only where the right edge would cut it. A label never goes
// where it would leave the plot.
bool LabelGoesLeft(const std::vector<double>& marks, size_t i, size_t label_chars, double x_min,
                   double x_max, bool any_x) {
  if (!any_x || x_max <= x_min) return false;
  // A character is about 1.1 % of the plot's width at the default size and font.
  const double width = (0.011 * static_cast<double>(label_chars) + 0.01) * (x_max - x_min);
  const double x = marks[i];
  const bool fits_left = x - width >= x_min, fits_right = x + width <= x_max;
  double nearest = std::numeric_limits<double>::infinity(), nearest_x = x;
  for (size_t j = 0; j < marks.size(); ++j) {
    if (j != i && std::abs(marks[j] - x) < nearest) {
      nearest = std::abs(marks[j] - x);
      nearest_x = marks[j];
    }
  }
  if (nearest < width) {
    if (nearest_x > x && fits_left) return true;
    if (nearest_x < x && fits_right) return false;
  }
  return !fits_right && fits_left;
}

}  // namespace

Series Lines(std::string title, std::vector<Eigen::MatrixXd> curves, std::string color,
             double width) {
  Series s;
  s.title = std::move(title);
  s.curves = std::move(curves);
  s.color = std::move(color);
  s.line_width = width;
  return s;
}

Series Points(std::string title, std::vector<Eigen::MatrixXd> curves, std::string color,
              double size) {
  Series s = Lines(std::move(title), std::move(curves), std::move(color));
  s.style = "points";
  s.point_size = size;
  return s;
}

std::string GnuplotData(const Plot& plot) {
  std::string out;
  int block = 0;
  for (const Series& s : plot.series) {
    for (const Eigen::MatrixXd& curve : s.curves) {
      absl::StrAppend(&out, "# block ", block++, ": ", s.title, "\n");
      for (Eigen::Index r = 0; r < curve.rows(); ++r) {
        for (Eigen::Index c = 0; c < curve.cols(); ++c) {
          absl::StrAppend(&out, c ? " " : "", absl::StrFormat("%.6g", curve(r, c)));
        }
        out += "\n";
      }
      out += "\n\n";  // two blank lines end a gnuplot index block
    }
  }
  return out;
}

std::string GnuplotScript(const Plot& plot, const std::string& stem, const std::string& terminal) {
  std::string out =
      absl::StrCat("# Rendered by tdbn-experiments; re-run with: gnuplot ", stem, ".gp\n");
  // The legend beside the plot is as wide as its longest title: a long one would squeeze the plot
  // to half the picture (and push a title centred over it off the left edge), so the picture
  // grows by the legend's extra width instead. (gnuplot 5.4's legend below the plot covers the
  // x label.)
  size_t longest_title = 0;
  for (const Series& s : plot.series) longest_title = std::max(longest_title, s.title.size());
  const int width = plot.width + kPixelsPerLegendChar *
                                     static_cast<int>(std::max(longest_title, kLongestTitleBeside) -
                                                      kLongestTitleBeside);
  absl::StrAppend(&out, "set terminal ", terminal, " size ", width, ",", plot.height,
                  terminal == "pngcairo" ? " enhanced font 'Sans,11'" : "", "\n");
  absl::StrAppend(&out, "set output ", Quote(stem + ".png"), "\n");
  absl::StrAppend(&out, "set title ", Quote(plot.title), " noenhanced\n");
  absl::StrAppend(&out, "set xlabel ", Quote(plot.xlabel), " noenhanced\n");
  absl::StrAppend(&out, "set ylabel ", Quote(plot.ylabel), " noenhanced\n");
  if (!plot.y2label.empty()) {
    absl::StrAppend(&out, "set y2label ", Quote(plot.y2label), " noenhanced\nset y2tics\n");
  }
  if (plot.three_d) {
    absl::StrAppend(&out, "set zlabel ", Quote(plot.zlabel), " noenhanced\nset view 60, 30\n");
  }
  // gnuplot sizes the legend from a character width wider than the font's average, which leaves the
  // box of a long title a quarter too wide.
  absl::StrAppend(&out, "set grid\nset key outside right top box opaque noenhanced width ",
                  -static_cast<int>((std::max<size_t>(longest_title, 20) - 20) / 3), "\n");
  double x_min = 0, x_max = 0;
  bool any_x = false;
  for (const Series& s : plot.series) {
    for (const Eigen::MatrixXd& curve : s.curves) {
      if (curve.rows() == 0 || curve.cols() == 0) continue;
      x_min = any_x ? std::min(x_min, curve.col(0).minCoeff()) : curve.col(0).minCoeff();
      x_max = any_x ? std::max(x_max, curve.col(0).maxCoeff()) : curve.col(0).maxCoeff();
      any_x = true;
    }
  }
  const std::vector<double>& marks = plot.vertical_marks;
  for (size_t i = 0; i < marks.size(); ++i) {
    absl::StrAppend(&out, "set arrow from ", marks[i], ", graph 0 to ", marks[i],
                    ", graph 1 nohead dashtype 2 lc rgb '#555555' lw 1.5\n");
    if (i < plot.mark_labels.size()) {
      // Staggered heights so labels of nearby marks do not overlap.
      absl::StrAppend(&out, "set label ", Quote(plot.mark_labels[i]), " at ", marks[i], ", graph ",
                      0.97 - 0.05 * static_cast<double>(i % 3),
                      LabelGoesLeft(marks, i, plot.mark_labels[i].size(), x_min, x_max, any_x)
                          ? " offset -0.5,0 right"
                          : " offset 0.5,0 left",
                      " noenhanced\n");
    }
  }
  std::string plots;
  int block = 0;
  const std::string using_clause = plot.three_d ? "1:2:3" : "1:2";
  for (const Series& s : plot.series) {
    std::string with = absl::StrCat("with ", s.style);
    if (s.style.find("line") != std::string::npos) absl::StrAppend(&with, " lw ", s.line_width);
    if (s.style.find("point") != std::string::npos) {
      absl::StrAppend(&with, " pt ", s.point_type, " ps ", s.point_size);
    }
    if (!s.color.empty()) absl::StrAppend(&with, " lc rgb ", Quote(s.color));
    for (size_t c = 0; c < s.curves.size(); ++c, ++block) {
      absl::StrAppend(&plots, plots.empty() ? "" : ", \\\n     ", Quote(stem + ".dat"), " index ",
                      block, " using ", using_clause, s.on_y2 ? " axes x1y2" : "", " ", with,
                      c == 0 ? absl::StrCat(" title ", Quote(s.title)) : " notitle");
    }
  }
  absl::StrAppend(&out, plot.three_d ? "splot " : "plot ", plots, "\n");
  return out;
}

std::string DetectTerminal() {
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) return "";
  if (std::system("echo 'set terminal pngcairo' | gnuplot >/dev/null 2>&1") == 0) {
    return "pngcairo";
  }
  return "png";
}

absl::Status RenderPlot(const Plot& plot, const std::string& dir, const std::string& stem,
                        const std::string& terminal) {
  const std::string base = (std::filesystem::path(dir) / stem).string();
  if (auto s = util::WriteFileAtomically(base + ".dat", GnuplotData(plot)); !s.ok()) return s;
  if (auto s = util::WriteFileAtomically(base + ".gp", GnuplotScript(plot, stem, terminal));
      !s.ok()) {
    return s;
  }
  if (terminal.empty()) return absl::OkStatus();
  std::error_code ec;
  std::filesystem::remove(base + ".png", ec);
  const std::string command =
      absl::StrCat("cd ", ShellQuote(dir), " && gnuplot ", ShellQuote(stem + ".gp"), " 2>",
                   ShellQuote(stem + ".log"));
  const int rc = std::system(command.c_str());
  if (rc != 0 || !std::filesystem::exists(base + ".png")) {
    return absl::FailedPreconditionError(
        absl::StrCat("gnuplot failed (exit ", rc, ") on ", base, ".gp; see ", base, ".log"));
  }
  std::filesystem::remove(base + ".log", ec);
  return absl::OkStatus();
}

}  // namespace tdbn::experiments
