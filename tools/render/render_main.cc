// tdbn-render: draws a BVH motion as a filmstrip of side-view stick figures (PNG through gnuplot),
// for a quick look at generated motion without a 3-D package.
//   tdbn-render --bvh out/demo.bvh --out out/demo.png [--step 8] [--segments "0:walk,160:run"]
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/mocap/bvh.h"
#include "tools/cli/usage.h"
#include "tools/experiments/plot.h"

ABSL_FLAG(std::string, bvh, "", "BVH file to draw");
ABSL_FLAG(std::string, out, "", "PNG to write (a .dat and .gp are written next to it)");
ABSL_FLAG(int, step, 8, "draw every Nth frame");
ABSL_FLAG(std::string, segments, "",
          "colour and name frame ranges: \"0:walk,160:run,320:bend\" (first frame of each: the "
          "first 0, then increasing)");
ABSL_FLAG(std::string, title, "", "picture title (default: the file name)");

namespace {

using tdbn::experiments::Lines;
using tdbn::experiments::Plot;
using tdbn::experiments::Series;

int Fail(const std::string& message) {
  std::fprintf(stderr, "tdbn-render: %s\n", message.c_str());
  return 1;
}

// A mistake in the command line, said before anything is read: exit 2, as the other tools do.
int UsageError(const std::string& message) {
  std::fprintf(stderr, "tdbn-render: %s\n", message.c_str());
  return 2;
}

struct Segment {
  int first_frame;
  std::string name;
};

}  // namespace

int main(int argc, char** argv) {
  tdbn::cli::SetUsage("tdbn-render --bvh M.bvh --out M.png [--step N] [--segments ...]");
  const std::vector<std::string> positional = tdbn::cli::ParseCommandLine(argc, argv);
  if (positional.size() > 1) {
    return UsageError(absl::StrCat("unexpected argument '", positional[1],
                                   "' (everything is a flag: --bvh, --out, ...)"));
  }
  const std::string bvh_path = absl::GetFlag(FLAGS_bvh);
  const std::string out = absl::GetFlag(FLAGS_out);
  const int step = absl::GetFlag(FLAGS_step);
  if (bvh_path.empty() || out.empty()) return UsageError("--bvh and --out are required");
  if (out.size() < 5 || out.substr(out.size() - 4) != ".png") {
    return UsageError("--out must end in .png");
  }
  if (step < 1) return UsageError("--step must be at least 1");
  std::vector<Segment> segments;
  if (!absl::GetFlag(FLAGS_segments).empty()) {
    for (absl::string_view part : absl::StrSplit(absl::GetFlag(FLAGS_segments), ',')) {
      std::vector<std::string> kv = absl::StrSplit(part, absl::MaxSplits(':', 1));
      int frame = 0;
      if (kv.size() != 2 || !absl::SimpleAtoi(kv[0], &frame) || frame < 0 || kv[1].empty()) {
        return UsageError(absl::StrCat("bad --segments entry '", std::string(part),
                                       "': expected FIRST_FRAME:NAME"));
      }
      // Each frame is drawn in the last segment that starts at or before it, which takes the
      // segments in order from frame 0: out of order, "80:bend,0:walk" drew everything as walk,
      // and a first segment after 0 coloured the frames before it with its own name.
      if (segments.empty() && frame != 0) {
        return UsageError(absl::StrCat("--segments: the first entry '", std::string(part),
                                       "' must start at frame 0"));
      }
      if (!segments.empty() && frame <= segments.back().first_frame) {
        return UsageError(absl::StrCat("--segments: entry '", std::string(part),
                                       "' must start after frame ", segments.back().first_frame,
                                       " (first frames increase)"));
      }
      segments.push_back({frame, kv[1]});
    }
  }
  if (segments.empty()) segments.push_back({0, "motion"});

  absl::StatusOr<tdbn::mocap::BvhClip> clip = tdbn::mocap::ReadBvhFile(bvh_path);
  if (!clip.ok()) return Fail(std::string(clip.status().message()));
  const int frames = static_cast<int>(clip->frames.rows());
  if (frames == 0) return Fail(bvh_path + ": no frames");

  // Side view: the horizontal axis is the direction of travel on the ground (or x when the root
  // stays put), the vertical axis is up (+y).
  std::vector<Eigen::Vector3d> joints, ends;
  tdbn::mocap::BvhForwardKinematics(*clip, 0, &joints, &ends);
  const Eigen::Vector3d start = joints[0];
  tdbn::mocap::BvhForwardKinematics(*clip, frames - 1, &joints, &ends);
  Eigen::Vector3d travel = joints[0] - start;
  travel.y() = 0;
  const bool moves = travel.norm() > 1.0;
  const Eigen::Vector3d axis =
      moves ? Eigen::Vector3d(travel.normalized()) : Eigen::Vector3d::UnitX();
  // A figure that walks on the spot is spread out so the frames do not overlap.
  const double spread = moves ? 0.0 : 40.0;

  static const char* kColors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"};
  std::vector<Series> series;
  for (size_t s = 0; s < segments.size(); ++s) {
    series.push_back(Lines(segments[s].name, {}, kColors[s % 5], 1.2));
  }
  for (int f = 0; f < frames; f += step) {
    size_t seg = 0;
    while (seg + 1 < segments.size() && f >= segments[seg + 1].first_frame) ++seg;
    tdbn::mocap::BvhForwardKinematics(*clip, f, &joints, &ends);
    const double shift = spread * f / step;
    auto project = [&](const Eigen::Vector3d& p) {
      return Eigen::Vector2d((p - start).dot(axis) + shift, p.y());
    };
    for (size_t j = 0; j < clip->joints.size(); ++j) {
      const int parent = clip->joints[j].parent;
      auto add = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
        Eigen::MatrixXd bone(2, 2);
        bone.row(0) = project(a).transpose();
        bone.row(1) = project(b).transpose();
        series[seg].curves.push_back(bone);
      };
      if (parent >= 0) add(joints[parent], joints[j]);
      if (clip->joints[j].end_site) add(joints[j], ends[j]);
    }
  }

  Plot plot;
  plot.title = absl::GetFlag(FLAGS_title).empty()
                   ? absl::StrCat(bvh_path, ": every ", step, " frames")
                   : absl::GetFlag(FLAGS_title);
  plot.xlabel = moves ? "distance travelled (BVH units)" : "frame (spread out)";
  plot.ylabel = "height (BVH units)";
  plot.series = std::move(series);
  plot.width = 1600;
  plot.height = 420;
  const std::string stem_path = out.substr(0, out.size() - 4);
  const size_t slash = stem_path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : stem_path.substr(0, slash);
  const std::string stem = slash == std::string::npos ? stem_path : stem_path.substr(slash + 1);
  const std::string terminal = tdbn::experiments::DetectTerminal();
  if (terminal.empty()) return Fail("gnuplot is not installed (scripts/install-deps.sh)");
  absl::Status st = tdbn::experiments::RenderPlot(plot, dir, stem, terminal);
  if (!st.ok()) return Fail(std::string(st.message()));
  std::printf("tdbn-render: wrote %s (%d frames, every %d)\n", out.c_str(), frames, step);
  return 0;
}
