// tdbn-convert: ASF/AMC capture → BVH, CSV (the model's 59 joint angles) or AMC, optionally cut to
// a frame range and resampled (anti-aliased) to another frame rate. Writes atomically: on any error
// it prints one line "file:line: message" to stderr, exits non-zero and leaves no output file.
#include <cmath>
#include <cstdio>
#include <string>

#include "absl/flags/flag.h"
#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/data/features.h"
#include "core/data/layout.h"
#include "core/data/resample.h"
#include "core/mocap/amc.h"
#include "core/mocap/asf.h"
#include "core/mocap/bvh.h"
#include "core/util/file.h"
#include "tools/cli/usage.h"

ABSL_FLAG(std::string, asf, "", "ASF skeleton file (required)");
ABSL_FLAG(std::string, amc, "", "AMC motion file (required)");
ABSL_FLAG(std::string, out, "", "output file: .bvh, .csv or .amc (required)");
ABSL_FLAG(double, fps, 0, "output frame rate; must divide the capture rate (0 = capture rate)");
ABSL_FLAG(double, capture_fps, 120, "frame rate of the AMC file (CMU: 120)");
ABSL_FLAG(std::string, frames, "",
          "frame range A:B of the AMC file, 1-based and inclusive, at the capture rate");
ABSL_FLAG(double, scale, 1.0, "BVH only: length scale (e.g. 2.54/0.45 for CMU units to cm)");
ABSL_FLAG(bool, root_motion, false,
          "CSV only: root rotation relative to the heading plus the 4 root-motion features");

namespace tdbn {
namespace {

absl::Status ParseRange(const std::string& text, int* first, int* last) {
  std::vector<std::string> parts = absl::StrSplit(text, ':');
  if (parts.size() != 2 || !absl::SimpleAtoi(parts[0], first) ||
      !absl::SimpleAtoi(parts[1], last) || *first < 1 || *last < *first) {
    return absl::InvalidArgumentError(
        absl::StrCat("--frames must be A:B with 1 <= A <= B, not '", text, "'"));
  }
  return absl::OkStatus();
}

std::string FormatCsv(const mocap::Skeleton& skeleton, const data::ChannelLayout& layout,
                      const mocap::Motion& motion, const data::FeatureMatrix& features) {
  std::string out = "frame,time";
  for (const std::string& name : layout.feature_names) absl::StrAppend(&out, ",", name);
  out += '\n';
  (void)skeleton;
  for (int f = 0; f < features.rows(); ++f) {
    absl::StrAppendFormat(&out, "%d,%.6f", f, f / motion.fps);
    for (int c = 0; c < features.cols(); ++c) absl::StrAppendFormat(&out, ",%.6g", features(f, c));
    out += '\n';
  }
  return out;
}

absl::Status Run() {
  const std::string asf = absl::GetFlag(FLAGS_asf), amc = absl::GetFlag(FLAGS_amc),
                    out = absl::GetFlag(FLAGS_out);
  if (asf.empty() || amc.empty() || out.empty()) {
    return absl::InvalidArgumentError("--asf, --amc and --out are required (see --help)");
  }
  const size_t dot = out.rfind('.');
  const std::string ext = dot == std::string::npos ? "" : absl::AsciiStrToLower(out.substr(dot));
  if (ext != ".bvh" && ext != ".csv" && ext != ".amc") {
    return absl::InvalidArgumentError(absl::StrCat(out, ": output must end in .bvh, .csv or .amc"));
  }
  int first = 1, last = 0;
  if (!absl::GetFlag(FLAGS_frames).empty()) {
    if (absl::Status s = ParseRange(absl::GetFlag(FLAGS_frames), &first, &last); !s.ok()) return s;
  }
  const double scale = absl::GetFlag(FLAGS_scale);
  if (!(scale > 0) || !std::isfinite(scale)) {
    return absl::InvalidArgumentError("--scale must be positive");
  }

  // Only 0 means the capture rate: a negative or NaN rate is a mistake, not a request for it.
  const double out_fps = absl::GetFlag(FLAGS_fps);
  if (!(out_fps >= 0) || !std::isfinite(out_fps)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--fps must be a positive number, or 0 for the capture rate, not ", out_fps));
  }
  const double capture_fps = absl::GetFlag(FLAGS_capture_fps);
  if (!(capture_fps > 0) || !std::isfinite(capture_fps)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--capture_fps must be a positive number, not ", capture_fps));
  }

  absl::StatusOr<mocap::Skeleton> skeleton = mocap::ReadAsfFile(asf);
  if (!skeleton.ok()) return skeleton.status();
  absl::StatusOr<mocap::Motion> motion = mocap::ReadAmcFile(amc, *skeleton, capture_fps);
  if (!motion.ok()) return motion.status();
  if (last == 0) last = motion->num_frames();
  if (last > motion->num_frames()) {
    return absl::InvalidArgumentError(absl::StrCat(
        amc, ": --frames ", first, ":", last, " is beyond its ", motion->num_frames(), " frames"));
  }
  absl::StatusOr<mocap::Motion> slice = data::SliceFrames(*motion, first - 1, last);
  if (!slice.ok()) return slice.status();
  const double fps = out_fps > 0 ? out_fps : slice->fps;
  absl::StatusOr<mocap::Motion> resampled = data::Resample(*skeleton, *slice, fps);
  if (!resampled.ok()) return resampled.status();

  std::string text;
  if (ext == ".bvh") {
    absl::StatusOr<std::string> bvh = mocap::FormatBvh(*skeleton, *resampled, {.scale = scale});
    if (!bvh.ok()) return bvh.status();
    text = *std::move(bvh);
  } else if (ext == ".amc") {
    text = mocap::FormatAmc(*skeleton, *resampled);
  } else {
    absl::StatusOr<data::ChannelLayout> layout =
        data::MakeLayout(*skeleton, absl::GetFlag(FLAGS_root_motion));
    if (!layout.ok()) return layout.status();
    absl::StatusOr<data::FeatureMatrix> features =
        data::MotionToFeatures(*skeleton, *layout, *resampled);
    if (!features.ok()) return features.status();
    text = FormatCsv(*skeleton, *layout, *resampled, *features);
  }
  return util::WriteFileAtomically(out, text);
}

}  // namespace
}  // namespace tdbn

int main(int argc, char** argv) {
  tdbn::cli::SetUsage(
      "converts CMU ASF/AMC motion capture.\n"
      "  tdbn-convert --asf S.asf --amc M.amc --out M.bvh [--fps 40] [--frames A:B] [--scale s]\n"
      "  tdbn-convert --asf S.asf --amc M.amc --out M.csv [--fps 40]   (59 joint angles)\n"
      "  tdbn-convert --asf S.asf --amc M.amc --out M.amc --frames A:B [--fps 40]");
  const std::vector<std::string> rest = tdbn::cli::ParseCommandLine(argc, argv);
  if (rest.size() > 1) {
    std::fprintf(stderr, "tdbn-convert: unexpected argument '%s'\n", rest[1].c_str());
    return 2;
  }
  absl::Status status = tdbn::Run();
  if (!status.ok()) {
    std::fprintf(stderr, "%s\n", std::string(status.message()).c_str());
    return 1;
  }
  return 0;
}
