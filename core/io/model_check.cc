#include "core/io/model_check.h"

#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace tdbn::io {
namespace {

using model::MatrixF;
using model::VectorF;

absl::Status Inconsistent(const std::string& message) {
  return absl::InvalidArgumentError(absl::StrCat("inconsistent model: ", message));
}

absl::Status CheckMatrix(const MatrixF& m, Eigen::Index rows, Eigen::Index cols,
                         const std::string& what) {
  if (m.rows() != rows || m.cols() != cols) {
    return Inconsistent(
        absl::StrCat(what, " is ", m.rows(), "x", m.cols(), ", expected ", rows, "x", cols));
  }
  if (!m.allFinite()) return Inconsistent(absl::StrCat(what, " has a non-finite value"));
  return absl::OkStatus();
}

absl::Status CheckVector(const VectorF& v, Eigen::Index size, const std::string& what) {
  if (v.size() != size) {
    return Inconsistent(absl::StrCat(what, " has ", v.size(), " values, expected ", size));
  }
  if (!v.allFinite()) return Inconsistent(absl::StrCat(what, " has a non-finite value"));
  return absl::OkStatus();
}

bool Finite(const Eigen::Vector3d& v) { return v.allFinite(); }

absl::Status CheckSkeleton(const mocap::Skeleton& s) {
  const int n = static_cast<int>(s.bones.size());
  if (n == 0) return Inconsistent("skeleton has no bones");
  if (!std::isfinite(s.mass) || !std::isfinite(s.length_unit) || s.length_unit <= 0 ||
      !Finite(s.root_position) || !Finite(s.root_orientation_deg)) {
    return Inconsistent("skeleton has a non-finite or non-positive unit, mass or root value");
  }
  std::set<std::string> names;
  for (int i = 0; i < n; ++i) {
    const mocap::Bone& b = s.bones[i];
    const std::string what = absl::StrCat("skeleton bone ", i, " (", b.name, ")");
    if (b.name.empty() || !names.insert(b.name).second) {
      return Inconsistent(absl::StrCat(what, " has an empty or duplicate name"));
    }
    if (!Finite(b.direction) || !Finite(b.axis_deg) || !std::isfinite(b.length) || b.length < 0) {
      return Inconsistent(absl::StrCat(what, " has a non-finite or negative value"));
    }
    if (i == 0 ? b.parent != -1 : (b.parent < 0 || b.parent >= n || b.parent == i)) {
      return Inconsistent(absl::StrCat(what, " has parent ", b.parent));
    }
    if (b.dofs.size() > 6) return Inconsistent(absl::StrCat(what, " has more than 6 dofs"));
    for (int child : b.children) {
      if (child <= 0 || child >= n || s.bones[child].parent != i) {
        return Inconsistent(absl::StrCat(what, " lists child ", child, " whose parent differs"));
      }
    }
  }
  // Every bone must reach the root: no cycles.
  for (int i = 0; i < n; ++i) {
    int steps = 0;
    for (int b = i; b != 0; b = s.bones[b].parent) {
      if (++steps > n) return Inconsistent(absl::StrCat("skeleton bone ", i, " is in a cycle"));
    }
  }
  // The children lists must be exactly the inverse of the parents: walking them (forward
  // kinematics, BVH export) visits each bone once.
  size_t listed = 0;
  for (const mocap::Bone& b : s.bones) listed += b.children.size();
  std::vector<bool> seen(n, false);
  for (const mocap::Bone& b : s.bones) {
    for (int child : b.children) {
      if (seen[child]) {
        return Inconsistent(absl::StrCat("skeleton bone ", child, " is listed as a child twice"));
      }
      seen[child] = true;
    }
  }
  if (listed != static_cast<size_t>(n - 1)) {
    return Inconsistent(
        absl::StrCat("skeleton lists ", listed, " children for ", n - 1, " non-root bones"));
  }
  return absl::OkStatus();
}

absl::Status CheckLayout(const mocap::Skeleton& s, const data::ChannelLayout& layout) {
  std::set<std::pair<int, mocap::Dof>> channels;
  for (size_t i = 0; i < layout.joint_channels.size(); ++i) {
    const mocap::Channel& c = layout.joint_channels[i];
    if (!channels.insert({c.bone, c.dof}).second) {
      return Inconsistent(absl::StrCat("layout joint channel ", i, " repeats an earlier one"));
    }
    bool found = false;
    if (c.bone >= 0 && c.bone < static_cast<int>(s.bones.size())) {
      for (mocap::Dof dof : s.bones[c.bone].dofs) found |= dof == c.dof;
    }
    if (!found) {
      return Inconsistent(absl::StrCat("layout joint channel ", i, " names bone ", c.bone,
                                       " and a dof that bone does not have"));
    }
  }
  const int num_features = layout.num_features();
  if (static_cast<int>(layout.feature_names.size()) != num_features) {
    return Inconsistent(absl::StrCat("layout has ", layout.feature_names.size(),
                                     " feature names, expected ", num_features));
  }
  std::set<std::string> feature_names;
  for (size_t i = 0; i < layout.feature_names.size(); ++i) {
    if (layout.feature_names[i].empty() || !feature_names.insert(layout.feature_names[i]).second) {
      return Inconsistent(absl::StrCat("layout feature ", i, " has an empty or duplicate name"));
    }
  }
  std::vector<int> owner(num_features, -1);
  for (int part = 0; part < data::kNumBodyParts; ++part) {
    if (layout.part_features[part].empty()) {
      return Inconsistent(absl::StrCat("layout part ", part, " has no features"));
    }
    for (int f : layout.part_features[part]) {
      if (f < 0 || f >= num_features) {
        return Inconsistent(
            absl::StrCat("layout part ", part, " names feature ", f, " of ", num_features));
      }
      if (owner[f] != -1) {
        return Inconsistent(
            absl::StrCat("layout feature ", f, " is in parts ", owner[f], " and ", part));
      }
      owner[f] = part;
    }
  }
  for (int f = 0; f < num_features; ++f) {
    if (owner[f] == -1) return Inconsistent(absl::StrCat("layout feature ", f, " is in no part"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status CheckModel(const model::Model& m) {
  // The range a recipe allows; frame timestamps (index x 1e9 / fps) must not overflow.
  if (!(m.fps >= 1 && m.fps <= 1000)) {
    return Inconsistent(absl::StrCat("fps is ", m.fps, ", must be in [1, 1000]"));
  }
  if (absl::Status s = CheckSkeleton(m.skeleton); !s.ok()) return s;
  if (absl::Status s = CheckLayout(m.skeleton, m.layout); !s.ok()) return s;
  const int num_features = m.layout.num_features();
  if (absl::Status s = CheckVector(m.normalizer.mean, num_features, "normalizer.mean"); !s.ok()) {
    return s;
  }
  if (absl::Status s = CheckVector(m.normalizer.stddev, num_features, "normalizer.stddev");
      !s.ok()) {
    return s;
  }
  if ((m.normalizer.stddev.array() <= 0).any()) {
    return Inconsistent("normalizer.stddev has a value <= 0");
  }

  int code_size = 0;
  for (int part = 0; part < data::kNumBodyParts; ++part) {
    const model::RbmParams& rbm = m.parts[part];
    const std::string what = absl::StrCat("part RBM ", part);
    const Eigen::Index visible = static_cast<Eigen::Index>(m.layout.part_features[part].size());
    if (rbm.w.cols() < 1) return Inconsistent(absl::StrCat(what, " has no hidden units"));
    if (absl::Status s = CheckMatrix(rbm.w, visible, rbm.w.cols(), what + " w"); !s.ok()) return s;
    if (absl::Status s = CheckVector(rbm.b, visible, what + " b"); !s.ok()) return s;
    if (absl::Status s = CheckVector(rbm.c, rbm.w.cols(), what + " c"); !s.ok()) return s;
    if (const model::LinearDecoder& d = m.decoders[part]; !d.tied() || d.b.size() != 0) {
      if (absl::Status s = CheckMatrix(d.w, visible, rbm.w.cols(), what + " decoder_w"); !s.ok()) {
        return s;
      }
      if (absl::Status s = CheckVector(d.b, visible, what + " decoder_b"); !s.ok()) return s;
    }
    code_size += static_cast<int>(rbm.w.cols());
  }

  const model::CrbmParams& crbm = m.crbm;
  if (crbm.order < 1 || crbm.num_control < 0 || crbm.num_free_hidden < 0) {
    return Inconsistent(absl::StrCat("crbm has order ", crbm.order, ", ", crbm.num_control,
                                     " control and ", crbm.num_free_hidden, " free hidden units"));
  }
  const Eigen::Index hidden = crbm.num_control + crbm.num_free_hidden;
  const Eigen::Index past = Eigen::Index{crbm.order} * code_size;
  if (absl::Status s = CheckMatrix(crbm.w, code_size, hidden, "crbm.w"); !s.ok()) return s;
  if (absl::Status s = CheckMatrix(crbm.a, code_size, past, "crbm.a"); !s.ok()) return s;
  if (absl::Status s = CheckMatrix(crbm.bp, hidden, past, "crbm.b_past"); !s.ok()) return s;
  if (absl::Status s = CheckVector(crbm.b, code_size, "crbm.b"); !s.ok()) return s;
  if (absl::Status s = CheckVector(crbm.c, hidden, "crbm.c"); !s.ok()) return s;

  std::set<std::string> control_names;
  for (const model::ControlDef& control : m.controls) {
    const std::string what = absl::StrCat("control \"", control.name, "\"");
    if (control.name.empty() || !control_names.insert(control.name).second) {
      return Inconsistent(absl::StrCat(what, " has an empty or duplicate name"));
    }
    if (absl::Status s = CheckVector(control.pattern, crbm.num_control, what + " pattern");
        !s.ok()) {
      return s;
    }
    if ((control.pattern.array() < 0).any() || (control.pattern.array() > 1).any()) {
      return Inconsistent(what + " pattern has a value outside [0, 1]");
    }
  }
  std::set<std::string> clip_names;
  for (const model::Model::SeedClip& clip : m.seed_clips) {
    // A session names its start clip: two of one name would make that ambiguous.
    if (clip.name.empty() || !clip_names.insert(clip.name).second) {
      return Inconsistent(
          absl::StrCat("seed clip \"", clip.name, "\" has an empty or duplicate name"));
    }
    if (absl::Status s = CheckMatrix(clip.codes, code_size, clip.codes.cols(),
                                     absl::StrCat("seed clip \"", clip.name, "\" codes"));
        !s.ok()) {
      return s;
    }
  }
  return absl::OkStatus();
}

}  // namespace tdbn::io
