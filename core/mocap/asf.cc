#include "core/mocap/asf.h"

#include <cmath>
#include <optional>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/mocap/text_reader.h"
#include "core/util/file.h"

namespace tdbn::mocap {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
constexpr int kMaxBones = 1000;

std::optional<Dof> ParseDof(absl::string_view token) {
  std::string t = absl::AsciiStrToLower(token);
  if (t == "tx") return Dof::kTx;
  if (t == "ty") return Dof::kTy;
  if (t == "tz") return Dof::kTz;
  if (t == "rx") return Dof::kRx;
  if (t == "ry") return Dof::kRy;
  if (t == "rz") return Dof::kRz;
  return std::nullopt;
}

// A number, or +-inf for an unlimited side.
bool ParseLimit(absl::string_view token, double* value) {
  std::string lower = absl::AsciiStrToLower(token);
  if (lower == "inf" || lower == "+inf") {
    *value = INFINITY;
    return true;
  }
  if (lower == "-inf") {
    *value = -INFINITY;
    return true;
  }
  return ParseNumber(token, value);
}

// A bone's name starts the bone's lines in AMC files and names it in :hierarchy, so it must not
// read as anything else there. ('#' cannot start one: it starts a comment in ASF files too.)
std::optional<std::string> BadBoneNameReason(absl::string_view name) {
  const std::string lower = absl::AsciiStrToLower(name);
  if (lower == "root") return "is reserved for the root";
  if (lower == "end") return "would end :hierarchy";
  const char c = name[0];
  if (c == ':') return "would be a header keyword in an AMC file";
  if ((c >= '0' && c <= '9') || c == '-' || c == '+') {
    return "would be a frame number in an AMC file";
  }
  return std::nullopt;
}

enum class Section { kNone, kUnits, kDocumentation, kRoot, kBoneData, kHierarchy, kSkipped };

class AsfParser {
 public:
  AsfParser(absl::string_view text, absl::string_view filename) : reader_(text, filename) {}

  absl::StatusOr<Skeleton> Parse();

 private:
  absl::Status Error(absl::string_view message) const { return reader_.Error(message); }
  absl::Status ParseVec3(const std::vector<absl::string_view>& tokens, size_t first,
                         Eigen::Vector3d* out);
  absl::Status Keyword(const std::vector<absl::string_view>& tokens);
  absl::Status UnitsLine(const std::vector<absl::string_view>& tokens);
  absl::Status RootLine(const std::vector<absl::string_view>& tokens);
  absl::Status BoneLine(const std::vector<absl::string_view>& tokens);
  absl::Status FinishBone();
  absl::Status HierarchyLine(const std::vector<absl::string_view>& tokens);
  absl::Status Finish();

  TextReader reader_;
  Skeleton skeleton_;
  Section section_ = Section::kNone;
  bool seen_root_ = false, seen_bonedata_ = false, seen_hierarchy_ = false;
  bool root_order_ = false, root_axis_ = false;
  // Bone block state.
  bool in_bone_ = false;
  int bone_begin_line_ = 0;
  Bone bone_;
  bool bone_has_id_ = false, bone_has_name_ = false, bone_has_direction_ = false,
       bone_has_length_ = false, bone_has_axis_ = false;
  size_t limits_expected_ = 0;  // > 0 while limit lines are being read
  bool bone_has_limits_ = false;
  absl::flat_hash_map<std::string, int> bone_index_;
  // Hierarchy state.
  bool hierarchy_open_ = false, hierarchy_closed_ = false;
  int hierarchy_begin_line_ = 0;
};

absl::Status AsfParser::ParseVec3(const std::vector<absl::string_view>& tokens, size_t first,
                                  Eigen::Vector3d* out) {
  if (tokens.size() < first + 3) {
    return Error(absl::StrCat("'", tokens[0], "' needs 3 numbers"));
  }
  for (int i = 0; i < 3; ++i) {
    if (!ParseNumber(tokens[first + i], &(*out)[i])) {
      return Error(absl::StrCat("bad number '", tokens[first + i], "' in '", tokens[0], "'"));
    }
  }
  return absl::OkStatus();
}

absl::Status AsfParser::Keyword(const std::vector<absl::string_view>& tokens) {
  if (in_bone_) return Error(absl::StrCat("'", tokens[0], "' inside an unterminated bone block"));
  if (section_ == Section::kHierarchy && hierarchy_open_ && !hierarchy_closed_) {
    return Error(absl::StrCat("'", tokens[0], "' inside an unterminated :hierarchy"));
  }
  const absl::string_view key = tokens[0];
  if (key == ":version") {
    section_ = Section::kNone;
  } else if (key == ":name") {
    section_ = Section::kNone;
    if (tokens.size() >= 2) skeleton_.name = std::string(tokens[1]);
  } else if (key == ":units") {
    section_ = Section::kUnits;
  } else if (key == ":documentation") {
    section_ = Section::kDocumentation;
  } else if (key == ":root") {
    if (seen_root_) return Error("duplicate :root section");
    seen_root_ = true;
    section_ = Section::kRoot;
  } else if (key == ":bonedata") {
    if (seen_bonedata_) return Error("duplicate :bonedata section");
    seen_bonedata_ = true;
    section_ = Section::kBoneData;
  } else if (key == ":hierarchy") {
    if (seen_hierarchy_) return Error("duplicate :hierarchy section");
    if (!seen_bonedata_) return Error(":hierarchy before :bonedata");
    seen_hierarchy_ = true;
    section_ = Section::kHierarchy;
  } else {
    section_ = Section::kSkipped;  // e.g. :skin
  }
  return absl::OkStatus();
}

absl::Status AsfParser::UnitsLine(const std::vector<absl::string_view>& tokens) {
  if (tokens.size() != 2) return Error("units line must be 'name value'");
  const std::string key = absl::AsciiStrToLower(tokens[0]);
  if (key == "angle") {
    std::string v = absl::AsciiStrToLower(tokens[1]);
    if (v == "deg") {
      skeleton_.degrees = true;
    } else if (v == "rad") {
      skeleton_.degrees = false;
    } else {
      return Error(absl::StrCat("angle unit must be deg or rad, not '", tokens[1], "'"));
    }
    return absl::OkStatus();
  }
  double value = 0;
  if (!ParseNumber(tokens[1], &value) || value <= 0) {
    return Error(absl::StrCat("bad unit value '", tokens[1], "'"));
  }
  if (key == "mass") skeleton_.mass = value;
  if (key == "length") skeleton_.length_unit = value;
  return absl::OkStatus();
}

bool ParseAxisOrderImpl(absl::string_view text, std::string* normalized, int axes[3]) {
  std::string upper = absl::AsciiStrToUpper(text);
  if (upper.size() != 3) return false;
  bool used[3] = {false, false, false};
  for (int i = 0; i < 3; ++i) {
    int a = upper[i] - 'X';
    if (a < 0 || a > 2 || used[a]) return false;
    used[a] = true;
    axes[i] = a;
  }
  *normalized = upper;
  return true;
}

absl::Status AsfParser::RootLine(const std::vector<absl::string_view>& tokens) {
  const std::string key = absl::AsciiStrToLower(tokens[0]);
  if (key == "order") {
    if (tokens.size() < 2 || tokens.size() > 7) return Error("root order needs 1 to 6 dofs");
    Bone& root = skeleton_.bones[0];
    root.dofs.clear();
    for (size_t i = 1; i < tokens.size(); ++i) {
      std::optional<Dof> dof = ParseDof(tokens[i]);
      if (!dof) return Error(absl::StrCat("unknown root dof '", tokens[i], "'"));
      for (Dof d : root.dofs) {
        if (d == *dof) return Error(absl::StrCat("repeated root dof '", tokens[i], "'"));
      }
      root.dofs.push_back(*dof);
    }
    root_order_ = true;
  } else if (key == "axis") {
    int axes[3];
    if (tokens.size() != 2 ||
        !ParseAxisOrderImpl(tokens[1], &skeleton_.bones[0].axis_order, axes)) {
      return Error("root axis must be a permutation of XYZ");
    }
    root_axis_ = true;
  } else if (key == "position") {
    return ParseVec3(tokens, 1, &skeleton_.root_position);
  } else if (key == "orientation") {
    absl::Status s = ParseVec3(tokens, 1, &skeleton_.root_orientation_deg);
    if (s.ok() && !skeleton_.degrees) skeleton_.root_orientation_deg *= kRadToDeg;
    return s;
  } else {
    return Error(absl::StrCat("unknown :root entry '", tokens[0], "'"));
  }
  return absl::OkStatus();
}

absl::Status AsfParser::FinishBone() {
  if (!bone_has_name_) return Error("bone without 'name'");
  if (!bone_has_direction_) return Error(absl::StrCat("bone '", bone_.name, "' has no direction"));
  if (!bone_has_length_) return Error(absl::StrCat("bone '", bone_.name, "' has no length"));
  if (!bone_has_axis_) return Error(absl::StrCat("bone '", bone_.name, "' has no axis"));
  if (!bone_has_id_) bone_.id = static_cast<int>(skeleton_.bones.size());
  if (limits_expected_ > 0 || (bone_has_limits_ && bone_.limits.size() != bone_.dofs.size())) {
    return Error(absl::StrCat("bone '", bone_.name, "' has ", bone_.dofs.size(), " dofs but ",
                              bone_.limits.size(), " limits"));
  }
  if (bone_index_.contains(bone_.name)) {
    return Error(absl::StrCat("duplicate bone '", bone_.name, "'"));
  }
  if (skeleton_.bones.size() >= kMaxBones) return Error("too many bones");
  const double norm = bone_.direction.norm();
  if (norm > 0) {
    bone_.direction /= norm;
  } else if (bone_.length != 0) {
    return Error(absl::StrCat("bone '", bone_.name, "' has a zero direction"));
  }
  bone_index_[bone_.name] = static_cast<int>(skeleton_.bones.size());
  skeleton_.bones.push_back(std::move(bone_));
  in_bone_ = false;
  return absl::OkStatus();
}

absl::Status AsfParser::BoneLine(const std::vector<absl::string_view>& tokens) {
  const std::string key = absl::AsciiStrToLower(tokens[0]);
  if (!in_bone_) {
    if (key != "begin") return Error(absl::StrCat("expected 'begin', got '", tokens[0], "'"));
    in_bone_ = true;
    bone_begin_line_ = reader_.line_number();
    bone_ = Bone();
    bone_.direction.setZero();
    bone_.axis_deg.setZero();
    bone_.axis_order = "XYZ";
    bone_has_id_ = bone_has_name_ = bone_has_direction_ = bone_has_length_ = bone_has_axis_ =
        bone_has_limits_ = false;
    limits_expected_ = 0;
    return absl::OkStatus();
  }
  if (limits_expected_ > 0 && !tokens[0].empty() && tokens[0][0] == '(') {
    // Continuation line of `limits`.
  } else if (limits_expected_ > 0 && key != "end") {
    return Error(absl::StrCat("bone '", bone_.name, "' has ", bone_.dofs.size(), " dofs but ",
                              bone_.limits.size(), " limits"));
  }
  if (key == "end") return FinishBone();
  if (key == "begin") return Error("'begin' inside a bone block");
  if (key == "id") {
    long id = 0;
    if (tokens.size() != 2 || !ParseInt(tokens[1], 0, 1000000, &id)) return Error("bad bone id");
    bone_.id = static_cast<int>(id);
    bone_has_id_ = true;
  } else if (key == "name") {
    if (tokens.size() == 1) return Error("'name' without a name (a '#' starts a comment)");
    if (tokens.size() != 2) return Error("bone name must be one word");
    if (std::optional<std::string> why = BadBoneNameReason(tokens[1])) {
      return Error(absl::StrCat("bone name '", tokens[1], "' ", *why));
    }
    bone_.name = std::string(tokens[1]);
    bone_has_name_ = true;
  } else if (key == "direction") {
    if (tokens.size() != 4) return Error("direction needs 3 numbers");
    if (absl::Status s = ParseVec3(tokens, 1, &bone_.direction); !s.ok()) return s;
    bone_has_direction_ = true;
  } else if (key == "length") {
    if (tokens.size() != 2 || !ParseNumber(tokens[1], &bone_.length) || bone_.length < 0) {
      return Error(absl::StrCat("bad length '", tokens.size() > 1 ? tokens[1] : "", "'"));
    }
    bone_has_length_ = true;
  } else if (key == "axis") {
    if (tokens.size() != 5) return Error("axis needs 3 angles and an order");
    if (absl::Status s = ParseVec3(tokens, 1, &bone_.axis_deg); !s.ok()) return s;
    if (!skeleton_.degrees) bone_.axis_deg *= kRadToDeg;
    int axes[3];
    if (!ParseAxisOrderImpl(tokens[4], &bone_.axis_order, axes)) {
      return Error(absl::StrCat("bad axis order '", tokens[4], "'"));
    }
    bone_has_axis_ = true;
  } else if (key == "dof") {
    if (tokens.size() < 2 || tokens.size() > 7) return Error("dof needs 1 to 6 entries");
    bone_.dofs.clear();
    for (size_t i = 1; i < tokens.size(); ++i) {
      std::optional<Dof> dof = ParseDof(tokens[i]);
      if (!dof) return Error(absl::StrCat("unsupported dof '", tokens[i], "'"));
      for (Dof d : bone_.dofs) {
        if (d == *dof) return Error(absl::StrCat("repeated dof '", tokens[i], "'"));
      }
      bone_.dofs.push_back(*dof);
    }
  } else if (key == "limits" || (limits_expected_ > 0 && tokens[0][0] == '(')) {
    size_t first = 0;
    if (key == "limits") {
      if (bone_has_limits_) return Error("duplicate limits");
      if (bone_.dofs.empty()) return Error("limits before dof");
      bone_has_limits_ = true;
      limits_expected_ = bone_.dofs.size();
      first = 1;
    }
    // Acclaim lets parentheses and commas separate limit values as whitespace does: "(-160 20)",
    // "(-160.0, 20.0)" and "( -160 20 )" are one pair.
    std::vector<absl::string_view> values;
    for (size_t i = first; i < tokens.size(); ++i) {
      for (absl::string_view v :
           absl::StrSplit(tokens[i], absl::ByAnyChar("(),"), absl::SkipEmpty())) {
        values.push_back(v);
      }
    }
    if (values.size() % 2 != 0 || values.empty()) {
      return Error("limits must be pairs '(min max)'");
    }
    for (size_t i = 0; i < values.size(); i += 2) {
      if (limits_expected_ == 0) {
        return Error(absl::StrCat("bone '", bone_.name, "' has more limits than its ",
                                  bone_.dofs.size(), " dofs"));
      }
      double lo = 0, hi = 0;
      if (!ParseLimit(values[i], &lo) || !ParseLimit(values[i + 1], &hi) || lo > hi) {
        return Error(absl::StrCat("bad limits '", values[i], " ", values[i + 1], "'"));
      }
      if (!skeleton_.degrees) {
        lo *= kRadToDeg;
        hi *= kRadToDeg;
      }
      bone_.limits.emplace_back(lo, hi);
      --limits_expected_;
    }
  } else if (key == "bodymass" || key == "cofmass") {
    // Optional physical properties: not needed for kinematics.
  } else {
    return Error(absl::StrCat("unknown bone entry '", tokens[0], "'"));
  }
  return absl::OkStatus();
}

absl::Status AsfParser::HierarchyLine(const std::vector<absl::string_view>& tokens) {
  if (!hierarchy_open_) {
    if (absl::AsciiStrToLower(tokens[0]) != "begin") return Error("expected 'begin' in :hierarchy");
    hierarchy_open_ = true;
    hierarchy_begin_line_ = reader_.line_number();
    return absl::OkStatus();
  }
  if (hierarchy_closed_) return Error("text after the end of :hierarchy");
  if (absl::AsciiStrToLower(tokens[0]) == "end") {
    hierarchy_closed_ = true;
    return absl::OkStatus();
  }
  if (tokens.size() < 2) return Error(absl::StrCat("'", tokens[0], "' has no children"));
  auto find = [&](absl::string_view name) -> int {
    if (name == "root") return 0;
    auto it = bone_index_.find(name);
    return it == bone_index_.end() ? -1 : it->second;
  };
  const int parent = find(tokens[0]);
  if (parent < 0) return Error(absl::StrCat("unknown bone '", tokens[0], "' in hierarchy"));
  for (size_t i = 1; i < tokens.size(); ++i) {
    const int child = find(tokens[i]);
    if (child < 0) return Error(absl::StrCat("unknown bone '", tokens[i], "' in hierarchy"));
    if (child == 0) return Error("root cannot be a child (cycle)");
    if (child == parent) return Error(absl::StrCat("bone '", tokens[i], "' is its own parent"));
    Bone& c = skeleton_.bones[child];
    if (c.parent >= 0) {
      return Error(absl::StrCat("bone '", tokens[i], "' already has parent '",
                                skeleton_.bones[c.parent].name, "'"));
    }
    // A new edge closes a cycle if the parent already descends from the child.
    for (int a = parent; a >= 0; a = skeleton_.bones[a].parent) {
      if (a == child) return Error(absl::StrCat("cycle through bone '", tokens[i], "'"));
    }
    c.parent = parent;
    skeleton_.bones[parent].children.push_back(child);
  }
  return absl::OkStatus();
}

absl::Status AsfParser::Finish() {
  const int last = reader_.line_number();
  if (in_bone_) {
    return reader_.ErrorAt(
        last, absl::StrCat("file ends inside the bone block begun at line ", bone_begin_line_));
  }
  if (!seen_root_) return reader_.ErrorAt(last, "missing :root section");
  if (!root_order_) return reader_.ErrorAt(last, "missing root 'order'");
  if (!root_axis_) return reader_.ErrorAt(last, "missing root 'axis'");
  if (!seen_bonedata_) return reader_.ErrorAt(last, "missing :bonedata section");
  if (!seen_hierarchy_) return reader_.ErrorAt(last, "missing :hierarchy section");
  if (!hierarchy_closed_) {
    return reader_.ErrorAt(last, hierarchy_open_
                                     ? absl::StrCat("file ends inside :hierarchy begun at line ",
                                                    hierarchy_begin_line_)
                                     : std::string(":hierarchy has no 'begin'"));
  }
  for (size_t i = 1; i < skeleton_.bones.size(); ++i) {
    if (skeleton_.bones[i].parent < 0) {
      return reader_.ErrorAt(
          last, absl::StrCat("bone '", skeleton_.bones[i].name, "' is not in the hierarchy"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Skeleton> AsfParser::Parse() {
  Bone root;
  root.name = "root";
  root.direction.setZero();
  root.axis_deg.setZero();
  root.axis_order = "XYZ";
  skeleton_.bones.push_back(root);
  bone_index_["root"] = 0;

  bool any = false;
  absl::string_view line;
  std::vector<absl::string_view> tokens;
  while (reader_.Next(&line)) {
    TokensInto(StripComment(line), &tokens);
    if (tokens.empty()) continue;
    any = true;
    absl::Status s;
    if (tokens[0][0] == ':') {
      s = Keyword(tokens);
    } else {
      switch (section_) {
        case Section::kNone:
          s = Error(absl::StrCat("unexpected '", tokens[0], "' outside a section"));
          break;
        case Section::kUnits:
          s = UnitsLine(tokens);
          break;
        case Section::kDocumentation:
        case Section::kSkipped:
          break;
        case Section::kRoot:
          s = RootLine(tokens);
          break;
        case Section::kBoneData:
          s = BoneLine(tokens);
          break;
        case Section::kHierarchy:
          s = HierarchyLine(tokens);
          break;
      }
    }
    if (!s.ok()) return s;
  }
  if (!reader_.status().ok()) return reader_.status();
  if (!any) return reader_.ErrorAt(std::max(1, reader_.line_number()), "empty file");
  if (absl::Status s = Finish(); !s.ok()) return s;
  return std::move(skeleton_);
}

}  // namespace

bool ParseAxisOrder(absl::string_view text, std::string* normalized, int axes[3]) {
  return ParseAxisOrderImpl(text, normalized, axes);
}

absl::StatusOr<Skeleton> ParseAsf(absl::string_view text, absl::string_view filename) {
  return AsfParser(text, filename).Parse();
}

absl::StatusOr<Skeleton> ReadAsfFile(const std::string& path) {
  absl::StatusOr<std::string> text = util::ReadFile(path, int64_t{64} << 20);
  if (!text.ok()) return text.status();
  return ParseAsf(*text, path);
}

}  // namespace tdbn::mocap
