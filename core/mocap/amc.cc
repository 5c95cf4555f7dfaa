#include "core/mocap/amc.h"

#include <algorithm>
#include <cmath>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/mocap/text_reader.h"
#include "core/util/file.h"

namespace tdbn::mocap {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

// An upper bound of the frames in `text`, so that the frame matrix is allocated once instead of
// grown and then copied (which peaked at about twice the values' size on top of the text): its
// lines whose first non-blank character could start a frame number, and no more complete frames
// than the text has room for (each value takes at least 2 bytes).
long FrameCapacity(absl::string_view text, int num_channels) {
  long lines = 0;
  for (size_t pos = 0; pos < text.size();) {
    while (pos < text.size() && (text[pos] == ' ' || text[pos] == '\t')) ++pos;
    if (pos < text.size()) {
      const char c = text[pos];
      if ((c >= '0' && c <= '9') || c == '-' || c == '+') ++lines;
    }
    const size_t end = text.find('\n', pos);
    if (end == absl::string_view::npos) break;
    pos = end + 1;
  }
  const long room = static_cast<long>(text.size() / (2 * static_cast<size_t>(num_channels) + 2));
  return std::min({lines, room, static_cast<long>(kMaxAmcFrames)});
}

}  // namespace

absl::StatusOr<Motion> ParseAmc(absl::string_view text, const Skeleton& skeleton,
                                absl::string_view filename, double fps) {
  // The rate is the caller's (AMC files do not store one), so the error names it, not a file line.
  if (!(fps > 0) || !std::isfinite(fps)) {
    return absl::InvalidArgumentError(
        absl::StrCat("capture frame rate for ", filename, " must be a positive number, not ", fps));
  }
  TextReader reader(text, filename);
  const int num_channels = skeleton.NumChannels();
  const std::vector<int> offsets = skeleton.ChannelOffsets();
  absl::flat_hash_map<std::string, int> bone_of_name;
  int bones_with_dofs = 0;
  for (size_t i = 0; i < skeleton.bones.size(); ++i) {
    bone_of_name[skeleton.bones[i].name] = static_cast<int>(i);
    if (!skeleton.bones[i].dofs.empty()) ++bones_with_dofs;
  }

  bool radians = false;
  bool any_content = false;
  long frame_number = 0;  // of the frame being read; 0 before the first
  int frame_line = 0;
  int bones_seen = 0;
  std::vector<int> seen_in_frame(skeleton.bones.size(), 0);
  Motion motion;
  motion.fps = fps;
  FrameMatrix& frames = motion.frames;
  frames.resize(FrameCapacity(text, num_channels), num_channels);
  std::vector<absl::string_view> tokens;
  double* row = nullptr;

  auto check_frame_complete = [&]() -> absl::Status {
    if (frame_number == 0 || bones_seen == bones_with_dofs) return absl::OkStatus();
    for (size_t b = 0; b < skeleton.bones.size(); ++b) {
      if (!skeleton.bones[b].dofs.empty() && seen_in_frame[b] != frame_number) {
        return reader.Error(absl::StrCat("frame ", frame_number, " (line ", frame_line,
                                         ") is missing bone '", skeleton.bones[b].name, "'"));
      }
    }
    return absl::OkStatus();
  };

  absl::string_view line;
  while (reader.Next(&line)) {
    TokensInto(StripComment(line), &tokens);
    if (tokens.empty()) continue;
    any_content = true;
    if (tokens[0][0] == ':') {
      if (frame_number > 0) return reader.Error("header keyword after the first frame");
      const std::string key = absl::AsciiStrToUpper(tokens[0]);
      if (key == ":DEGREES") {
        radians = false;
      } else if (key == ":RADIANS") {
        radians = true;
      } else if (key != ":FULLY-SPECIFIED") {
        return reader.Error(absl::StrCat("unknown header keyword '", tokens[0], "'"));
      }
      continue;
    }
    const char c = tokens[0][0];
    if ((c >= '0' && c <= '9') || c == '-' || c == '+') {
      long n = 0;
      if (tokens.size() != 1 || !ParseInt(tokens[0], -kMaxAmcFrames - 1, kMaxAmcFrames + 1, &n)) {
        return reader.Error(absl::StrCat("expected a frame number, got '", line, "'"));
      }
      if (absl::Status s = check_frame_complete(); !s.ok()) return s;
      if (n != frame_number + 1) {
        return reader.Error(
            absl::StrCat("frame number ", n, " where ", frame_number + 1, " was expected"));
      }
      if (n > kMaxAmcFrames)
        return reader.Error(absl::StrCat("more than ", kMaxAmcFrames, " frames"));
      frame_number = n;
      frame_line = reader.line_number();
      bones_seen = 0;
      if (n > frames.rows()) {
        // Only when the capacity guessed short; conservativeResize keeps the rows read so far.
        frames.conservativeResize(std::max<Eigen::Index>(2 * frames.rows(), n), num_channels);
      }
      row = frames.row(n - 1).data();
      std::fill(row, row + num_channels, 0.0);
      continue;
    }
    if (frame_number == 0) {
      return reader.Error(absl::StrCat("bone '", tokens[0], "' before the first frame number"));
    }
    auto it = bone_of_name.find(tokens[0]);
    if (it == bone_of_name.end()) {
      return reader.Error(absl::StrCat("unknown bone '", tokens[0], "'"));
    }
    const int b = it->second;
    const Bone& bone = skeleton.bones[b];
    if (bone.dofs.empty()) {
      return reader.Error(absl::StrCat("bone '", bone.name, "' has no dofs in the skeleton"));
    }
    if (seen_in_frame[b] == frame_number) {
      return reader.Error(absl::StrCat("bone '", bone.name, "' twice in frame ", frame_number));
    }
    if (tokens.size() - 1 != bone.dofs.size()) {
      return reader.Error(absl::StrCat("bone '", bone.name, "' has ", tokens.size() - 1,
                                       " values, the skeleton says ", bone.dofs.size()));
    }
    seen_in_frame[b] = static_cast<int>(frame_number);
    ++bones_seen;
    double* out = row + offsets[b];
    for (size_t k = 0; k < bone.dofs.size(); ++k) {
      if (!ParseNumber(tokens[k + 1], &out[k])) {
        return reader.Error(
            absl::StrCat("bad value '", tokens[k + 1], "' for bone '", bone.name, "'"));
      }
      // Within the parser's magnitude limit in degrees too, so a parsed motion formats back into
      // an AMC file that parses (found by amc_fuzz: 195803 rad).
      if (radians && IsRotation(bone.dofs[k])) {
        out[k] *= kRadToDeg;
        if (std::abs(out[k]) > kMaxMagnitude) {
          return reader.Error(absl::StrCat("value '", tokens[k + 1], "' for bone '", bone.name,
                                           "' is beyond ", kMaxMagnitude, " in degrees"));
        }
      }
    }
  }
  if (!reader.status().ok()) return reader.status();
  if (!any_content) return reader.ErrorAt(std::max(1, reader.line_number()), "empty file");
  if (frame_number == 0) return reader.Error("no frames");
  if (absl::Status s = check_frame_complete(); !s.ok()) return s;

  if (frames.rows() != frame_number) frames.conservativeResize(frame_number, num_channels);
  return motion;
}

absl::StatusOr<Motion> ReadAmcFile(const std::string& path, const Skeleton& skeleton, double fps) {
  absl::StatusOr<std::string> text = util::ReadFile(path);
  if (!text.ok()) return text.status();
  return ParseAmc(*text, skeleton, path, fps);
}

std::string FormatAmc(const Skeleton& skeleton, const Motion& motion) {
  std::string out = ":FULLY-SPECIFIED\n:DEGREES\n";
  const std::vector<int> offsets = skeleton.ChannelOffsets();
  for (int f = 0; f < motion.num_frames(); ++f) {
    absl::StrAppend(&out, f + 1, "\n");
    for (size_t b = 0; b < skeleton.bones.size(); ++b) {
      const Bone& bone = skeleton.bones[b];
      if (bone.dofs.empty()) continue;
      out += bone.name;
      for (size_t k = 0; k < bone.dofs.size(); ++k) {
        absl::StrAppendFormat(&out, " %.9g", motion.frames(f, offsets[b] + k));
      }
      out += '\n';
    }
  }
  return out;
}

}  // namespace tdbn::mocap
