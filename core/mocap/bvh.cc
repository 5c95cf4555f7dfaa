#include "core/mocap/bvh.h"

#include <cmath>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/mocap/fk.h"
#include "core/mocap/rotation.h"
#include "core/mocap/text_reader.h"
#include "core/util/file.h"

namespace tdbn::mocap {
namespace {

constexpr int kMaxBvhFrames = 10'000'000;
constexpr int kMaxBvhJoints = 10'000;
// Joint rotations are written as Zrotation Xrotation Yrotation: R = Rz * Rx * Ry, i.e. applied
// about Y first, then X, then Z.
constexpr std::array<int, 3> kZxyApplied = {1, 0, 2};

// ParseBvh refuses values beyond kMaxMagnitude (and non-finite ones) as corrupt, so the writer
// refuses to produce them rather than write a file no reader here can open. Returns the index of
// the first such component of `v`, or -1.
int FirstUnwritable(const Eigen::Vector3d& v) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(v[i]) || std::abs(v[i]) > kMaxMagnitude) return i;
  }
  return -1;
}

// `scale` is named for lengths, since a --scale that is too large is the likely cause.
absl::Status UnwritableError(absl::string_view where, absl::string_view what, double value,
                             std::optional<double> scale) {
  return absl::InvalidArgumentError(
      absl::StrCat("cannot write BVH: ", where, " ", what, " is ", value,
                   scale ? absl::StrCat(" at scale ", *scale) : "", ", beyond the ", kMaxMagnitude,
                   " a BVH reader accepts"));
}

absl::Status AppendHierarchy(const Skeleton& skeleton, int bone, int depth, double scale,
                             std::string* out) {
  static constexpr const char* kOffset[] = {"OFFSET x", "OFFSET y", "OFFSET z"};
  const std::string indent(2 * depth, ' ');
  const Bone& b = skeleton.bones[bone];
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  if (b.parent > 0) {
    const Bone& p = skeleton.bones[b.parent];
    offset = p.length * scale * p.direction;
  }
  if (int i = FirstUnwritable(offset); i >= 0) {
    return UnwritableError(absl::StrCat("joint '", b.name, "'"), kOffset[i], offset[i], scale);
  }
  absl::StrAppend(out, indent, bone == 0 ? "ROOT " : "JOINT ", b.name, "\n", indent, "{\n");
  absl::StrAppendFormat(out, "%s  OFFSET %.6f %.6f %.6f\n", indent, offset.x(), offset.y(),
                        offset.z());
  absl::StrAppend(out, indent,
                  bone == 0 ? "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
                              "Yrotation\n"
                            : "  CHANNELS 3 Zrotation Xrotation Yrotation\n");
  for (int child : b.children) {
    if (absl::Status s = AppendHierarchy(skeleton, child, depth + 1, scale, out); !s.ok()) {
      return s;
    }
  }
  if (b.children.empty()) {
    const Eigen::Vector3d end = b.length * scale * b.direction;
    if (int i = FirstUnwritable(end); i >= 0) {
      return UnwritableError(absl::StrCat("joint '", b.name, "' End Site"), kOffset[i], end[i],
                             scale);
    }
    absl::StrAppendFormat(out, "%s  End Site\n%s  {\n%s    OFFSET %.6f %.6f %.6f\n%s  }\n", indent,
                          indent, indent, end.x(), end.y(), end.z(), indent);
  }
  absl::StrAppend(out, indent, "}\n");
  return absl::OkStatus();
}

std::optional<BvhChannel> ParseChannel(absl::string_view name) {
  const std::string n = absl::AsciiStrToLower(name);
  if (n == "xposition") return BvhChannel::kXposition;
  if (n == "yposition") return BvhChannel::kYposition;
  if (n == "zposition") return BvhChannel::kZposition;
  if (n == "xrotation") return BvhChannel::kXrotation;
  if (n == "yrotation") return BvhChannel::kYrotation;
  if (n == "zrotation") return BvhChannel::kZrotation;
  return std::nullopt;
}

}  // namespace

absl::StatusOr<std::string> FormatBvh(const Skeleton& skeleton, const Motion& motion,
                                      const BvhWriteOptions& options) {
  // ParseBvh needs a positive frame time.
  if (!(motion.fps > 0) || !std::isfinite(motion.fps)) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot write BVH: frame rate ", motion.fps, " is not positive"));
  }
  std::string out = "HIERARCHY\n";
  if (absl::Status s = AppendHierarchy(skeleton, 0, 0, options.scale, &out); !s.ok()) return s;
  absl::StrAppendFormat(&out, "MOTION\nFrames: %d\nFrame Time: %.9g\n", motion.num_frames(),
                        1.0 / motion.fps);
  const Kinematics kinematics(skeleton);
  Pose pose;
  std::vector<std::optional<std::array<double, 3>>> previous(skeleton.bones.size());
  for (int f = 0; f < motion.num_frames(); ++f) {
    kinematics.Compute(motion.frames.row(f).data(), &pose);
    const Eigen::Vector3d p = pose.start[0] * options.scale;
    if (int i = FirstUnwritable(p); i >= 0) {
      static constexpr const char* kPosition[] = {"Xposition", "Yposition", "Zposition"};
      return UnwritableError(absl::StrCat("frame ", f, " joint '", skeleton.bones[0].name, "'"),
                             kPosition[i], p[i], options.scale);
    }
    absl::StrAppendFormat(&out, "%.6f %.6f %.6f", p.x(), p.y(), p.z());
    for (int b : kinematics.order()) {
      const std::array<double, 3> e = EulerAngles(pose.local[b], kZxyApplied, previous[b]);
      previous[b] = e;
      // In channel order. Unwrapped from frame to frame, an angle of a joint that keeps spinning
      // grows without bound.
      const Eigen::Vector3d zxy(e[2], e[1], e[0]);
      if (int i = FirstUnwritable(zxy); i >= 0) {
        static constexpr const char* kRotation[] = {"Zrotation", "Xrotation", "Yrotation"};
        return UnwritableError(absl::StrCat("frame ", f, " joint '", skeleton.bones[b].name, "'"),
                               kRotation[i], zxy[i], std::nullopt);
      }
      absl::StrAppendFormat(&out, " %.6f %.6f %.6f", zxy[0], zxy[1], zxy[2]);
    }
    out += '\n';
  }
  return out;
}

namespace {

// The hierarchy is free-form (braces may share lines), so it is read as a token stream. Tokens
// are pulled a line at a time as the parser needs them, so malformed input is reported as soon as
// it is reached, with memory bounded by one line's tokens rather than the whole hierarchy's.
class HierarchyTokens {
 public:
  explicit HierarchyTokens(TextReader* reader) : reader_(reader) {}

  // False at the MOTION line, at the end of input, or on a reader error (reader->status()).
  bool Peek(absl::string_view* token) {
    while (next_ >= line_tokens_.size()) {
      if (saw_motion_) return false;
      absl::string_view line;
      if (!reader_->Next(&line)) return false;
      TokensInto(line, &line_tokens_);
      next_ = 0;
      if (line_tokens_.empty()) continue;
      any_ = true;
      if (absl::AsciiStrToUpper(line_tokens_[0]) == "MOTION") {
        saw_motion_ = true;
        line_tokens_.clear();
        return false;
      }
      line_ = reader_->line_number();
    }
    *token = line_tokens_[next_];
    return true;
  }
  void Advance() { ++next_; }
  // The line of the token Peek returns, or of the last token when there is none.
  int line() const { return line_ > 0 ? line_ : reader_->line_number(); }
  bool saw_motion() const { return saw_motion_; }
  bool any() const { return any_; }

 private:
  TextReader* reader_;
  std::vector<absl::string_view> line_tokens_;
  size_t next_ = 0;
  int line_ = 0;
  bool saw_motion_ = false;
  bool any_ = false;
};

}  // namespace

absl::StatusOr<BvhClip> ParseBvh(absl::string_view text, absl::string_view filename) {
  TextReader reader(text, filename);
  BvhClip clip;
  HierarchyTokens tokens(&reader);
  absl::string_view token;
  if (!tokens.Peek(&token)) {
    if (!reader.status().ok()) return reader.status();
    if (!tokens.any()) return reader.ErrorAt(std::max(1, reader.line_number()), "empty file");
  }

  auto error_at_token = [&](absl::string_view message) {
    // A line the reader refused comes before anything the parser could say about it.
    if (!reader.status().ok()) return reader.status();
    return reader.ErrorAt(tokens.line(), message);
  };
  auto expect = [&](absl::string_view word) -> absl::Status {
    if (!tokens.Peek(&token) || absl::AsciiStrToUpper(token) != word) {
      return error_at_token(absl::StrCat("expected '", word, "'"));
    }
    tokens.Advance();
    return absl::OkStatus();
  };
  auto read_vec3 = [&](Eigen::Vector3d* v) -> absl::Status {
    for (int i = 0; i < 3; ++i) {
      if (!tokens.Peek(&token) || !ParseNumber(token, &(*v)[i])) {
        return error_at_token("OFFSET needs 3 finite numbers");
      }
      tokens.Advance();
    }
    return absl::OkStatus();
  };

  if (absl::Status s = expect("HIERARCHY"); !s.ok()) return s;
  if (absl::Status s = expect("ROOT"); !s.ok()) return s;
  std::vector<int> stack;  // open joints
  int num_channels = 0;
  auto open_joint = [&](int parent) -> absl::Status {
    if (!tokens.Peek(&token)) return error_at_token("joint name missing");
    if (clip.joints.size() >= kMaxBvhJoints) return error_at_token("too many joints");
    BvhJoint joint;
    joint.name = std::string(token);
    joint.parent = parent;
    tokens.Advance();
    if (absl::Status s = expect("{"); !s.ok()) return s;
    if (absl::Status s = expect("OFFSET"); !s.ok()) return s;
    if (absl::Status s = read_vec3(&joint.offset); !s.ok()) return s;
    if (tokens.Peek(&token) && absl::AsciiStrToUpper(token) == "CHANNELS") {
      tokens.Advance();
      long n = 0;
      if (!tokens.Peek(&token) || !ParseInt(token, 0, 6, &n)) {
        return error_at_token("CHANNELS needs a count from 0 to 6");
      }
      tokens.Advance();
      for (long k = 0; k < n; ++k) {
        std::optional<BvhChannel> c = tokens.Peek(&token) ? ParseChannel(token) : std::nullopt;
        if (!c) return error_at_token("expected a channel name (e.g. Zrotation)");
        joint.channels.push_back(*c);
        tokens.Advance();
      }
    }
    joint.first_channel = num_channels;
    num_channels += static_cast<int>(joint.channels.size());
    stack.push_back(static_cast<int>(clip.joints.size()));
    clip.joints.push_back(std::move(joint));
    return absl::OkStatus();
  };
  if (absl::Status s = open_joint(-1); !s.ok()) return s;
  while (!stack.empty()) {
    if (!tokens.Peek(&token)) {
      return error_at_token(tokens.saw_motion() ? "MOTION before the hierarchy was closed"
                                                : "file ends inside the hierarchy");
    }
    const std::string word = absl::AsciiStrToUpper(token);
    if (word == "JOINT") {
      tokens.Advance();
      if (absl::Status s = open_joint(stack.back()); !s.ok()) return s;
    } else if (word == "END") {
      tokens.Advance();
      if (absl::Status s = expect("SITE"); !s.ok()) return s;
      if (absl::Status s = expect("{"); !s.ok()) return s;
      if (absl::Status s = expect("OFFSET"); !s.ok()) return s;
      Eigen::Vector3d end;
      if (absl::Status s = read_vec3(&end); !s.ok()) return s;
      if (absl::Status s = expect("}"); !s.ok()) return s;
      BvhJoint& joint = clip.joints[stack.back()];
      if (joint.end_site) return error_at_token("second End Site in one joint");
      joint.end_site = end;
    } else if (word == "}") {
      tokens.Advance();
      stack.pop_back();
    } else {
      return error_at_token(absl::StrCat("unexpected '", token, "'"));
    }
  }
  if (tokens.Peek(&token)) return error_at_token("text after the root joint's closing brace");
  if (!reader.status().ok()) return reader.status();
  if (!tokens.saw_motion()) return reader.ErrorAt(reader.line_number(), "missing MOTION section");

  absl::string_view line;
  std::vector<absl::string_view> line_tokens;
  // Frames: N / Frame Time: t
  long num_frames = -1;
  clip.frame_time = -1;
  while (num_frames < 0 || clip.frame_time < 0) {
    if (!reader.Next(&line)) {
      if (!reader.status().ok()) return reader.status();
      return reader.Error("file ends before 'Frames:' and 'Frame Time:'");
    }
    TokensInto(line, &line_tokens);
    if (line_tokens.empty()) continue;
    if (line_tokens.size() == 2 && absl::AsciiStrToLower(line_tokens[0]) == "frames:") {
      if (!ParseInt(line_tokens[1], 0, kMaxBvhFrames, &num_frames)) {
        return reader.Error(absl::StrCat("bad frame count (0 to ", kMaxBvhFrames, ")"));
      }
    } else if (line_tokens.size() == 3 && absl::AsciiStrToLower(line_tokens[0]) == "frame" &&
               absl::AsciiStrToLower(line_tokens[1]) == "time:") {
      if (!ParseNumber(line_tokens[2], &clip.frame_time) || clip.frame_time <= 0) {
        return reader.Error("bad frame time");
      }
    } else {
      return reader.Error("expected 'Frames: N' and 'Frame Time: t'");
    }
  }
  if (static_cast<int64_t>(num_frames) * num_channels * 2 > static_cast<int64_t>(text.size())) {
    return reader.Error(absl::StrCat("file too short for ", num_frames, " frames"));
  }
  clip.frames.resize(num_frames, num_channels);
  long f = 0;
  while (reader.Next(&line)) {
    TokensInto(line, &line_tokens);
    if (line_tokens.empty()) continue;
    if (f >= num_frames) return reader.Error(absl::StrCat("more than ", num_frames, " frames"));
    if (static_cast<int>(line_tokens.size()) != num_channels) {
      return reader.Error(
          absl::StrCat("frame has ", line_tokens.size(), " values, expected ", num_channels));
    }
    for (int c = 0; c < num_channels; ++c) {
      if (!ParseNumber(line_tokens[c], &clip.frames(f, c))) {
        return reader.Error(absl::StrCat("bad value '", line_tokens[c], "'"));
      }
    }
    ++f;
  }
  if (!reader.status().ok()) return reader.status();
  if (f != num_frames) {
    return reader.Error(absl::StrCat("file has ", f, " frames, header says ", num_frames));
  }
  return clip;
}

absl::StatusOr<BvhClip> ReadBvhFile(const std::string& path) {
  absl::StatusOr<std::string> text = util::ReadFile(path);
  if (!text.ok()) return text.status();
  return ParseBvh(*text, path);
}

void BvhForwardKinematics(const BvhClip& clip, int frame, std::vector<Eigen::Vector3d>* joints,
                          std::vector<Eigen::Vector3d>* end_sites) {
  const size_t n = clip.joints.size();
  joints->resize(n);
  end_sites->resize(n);
  std::vector<Eigen::Matrix3d> world(n);
  const double* values = clip.frames.row(frame).data();
  for (size_t j = 0; j < n; ++j) {
    const BvhJoint& joint = clip.joints[j];
    Eigen::Vector3d translation = joint.offset;
    Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
    for (size_t k = 0; k < joint.channels.size(); ++k) {
      const double v = values[joint.first_channel + k];
      const int c = static_cast<int>(joint.channels[k]);
      if (c < 3) {
        translation[c] += v;
      } else {
        rotation = rotation * AxisRotation(c - 3, v);
      }
    }
    if (joint.parent < 0) {
      (*joints)[j] = translation;
      world[j] = rotation;
    } else {
      (*joints)[j] = (*joints)[joint.parent] + world[joint.parent] * translation;
      world[j] = world[joint.parent] * rotation;
    }
    (*end_sites)[j] = joint.end_site ? Eigen::Vector3d((*joints)[j] + world[j] * *joint.end_site)
                                     : Eigen::Vector3d::Zero();
  }
}

}  // namespace tdbn::mocap
