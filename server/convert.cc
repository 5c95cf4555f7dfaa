#include "server/convert.h"

#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"

namespace tdbn::server {
namespace {

absl::Status Invalid(absl::string_view field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

bool HasControl(const model::Model& model, const std::string& name) {
  for (const auto& c : model.controls) {
    if (c.name == name) return true;
  }
  return false;
}

std::string ControlNames(const model::Model& model) {
  std::string out;
  for (const auto& c : model.controls) absl::StrAppend(&out, out.empty() ? "" : ", ", c.name);
  return out;
}

v1::Vec3 ToVec3(const Eigen::Vector3d& v) {
  v1::Vec3 out;
  out.set_x(v.x());
  out.set_y(v.y());
  out.set_z(v.z());
  return out;
}

}  // namespace

absl::StatusOr<ResolvedControl> ResolveControl(const v1::Control& control,
                                               const model::Model& model, absl::string_view field) {
  ResolvedControl out;
  out.proto = control;
  switch (control.kind_case()) {
    case v1::Control::KIND_NOT_SET:
      return Invalid(field, "no control set (one of named, gait, mix is required)");
    case v1::Control::kNamed:
      if (!HasControl(model, control.named())) {
        return Invalid(absl::StrCat(field, ".named"),
                       absl::StrCat("unknown control \"", control.named(),
                                    "\"; the model has: ", ControlNames(model)));
      }
      out.mix = model::Named(control.named());
      break;
    case v1::Control::kGait: {
      const float g = control.gait();
      if (!std::isfinite(g) || g < 0 || g > 1) {
        return Invalid(absl::StrCat(field, ".gait"),
                       absl::StrCat("gait must be in [0, 1], got ", g));
      }
      if (model.controls.size() < 2) {
        return Invalid(absl::StrCat(field, ".gait"), "the model has fewer than two controls");
      }
      // Real names rather than Gait()'s "#0"/"#1", so frames echo readable weights.
      out.mix.weights = {{model.controls[0].name, 1 - g}, {model.controls[1].name, g}};
      break;
    }
    case v1::Control::kMix: {
      const std::string f = absl::StrCat(field, ".mix.weights");
      if (control.mix().weights().empty()) return Invalid(f, "at least one weight is required");
      std::set<std::string> seen;
      for (const auto& w : control.mix().weights()) {
        if (!HasControl(model, w.name())) {
          return Invalid(f, absl::StrCat("unknown control \"", w.name(),
                                         "\"; the model has: ", ControlNames(model)));
        }
        if (!seen.insert(w.name()).second) {
          return Invalid(f, absl::StrCat("control \"", w.name(), "\" given twice"));
        }
        if (!std::isfinite(w.weight()) || w.weight() < 0 || w.weight() > 1) {
          return Invalid(
              f, absl::StrCat("weight of \"", w.name(), "\" must be in [0, 1], got ", w.weight()));
        }
        out.mix.weights.emplace_back(w.name(), w.weight());
      }
      break;
    }
  }
  auto pattern = model::ControlPattern(model, out.mix);
  if (!pattern.ok()) return Invalid(field, pattern.status().message());
  out.pattern = *std::move(pattern);
  return out;
}

absl::StatusOr<ResolvedControl> DefaultControl(const model::Model& model) {
  if (model.controls.empty()) {
    // A single-motion model has no control units: an empty pattern.
    ResolvedControl out;
    out.pattern = model::VectorF::Zero(model.crbm.num_control);
    return out;
  }
  v1::Control c;
  c.set_named(model.controls.front().name);
  return ResolveControl(c, model, "initial_control");
}

absl::StatusOr<data::BodyPart> ToBodyPart(v1::BodyPart part, absl::string_view field) {
  switch (part) {
    case v1::BODY_PART_TRUNK:
      return data::BodyPart::kTrunk;
    case v1::BODY_PART_LEFT_ARM:
      return data::BodyPart::kLeftArm;
    case v1::BODY_PART_RIGHT_ARM:
      return data::BodyPart::kRightArm;
    case v1::BODY_PART_LEFT_LEG:
      return data::BodyPart::kLeftLeg;
    case v1::BODY_PART_RIGHT_LEG:
      return data::BodyPart::kRightLeg;
    default:
      return Invalid(field, absl::StrCat("body part required, got ", static_cast<int>(part)));
  }
}

v1::BodyPart ToProtoBodyPart(data::BodyPart part) {
  return static_cast<v1::BodyPart>(static_cast<int>(part) + 1);
}

v1::Dof ToProtoDof(mocap::Dof dof) { return static_cast<v1::Dof>(static_cast<int>(dof) + 1); }

v1::ModelInfo ToModelInfo(const std::string& name, const model::Model& model) {
  v1::ModelInfo info;
  info.set_name(name);
  const mocap::Skeleton& sk = model.skeleton;
  v1::Skeleton* s = info.mutable_skeleton();
  s->set_name(sk.name);
  s->set_length_unit(sk.length_unit);
  s->set_mass(sk.mass);
  *s->mutable_root_position() = ToVec3(sk.root_position);
  *s->mutable_root_orientation_deg() = ToVec3(sk.root_orientation_deg);
  s->set_angle_unit("deg");
  for (const mocap::Bone& b : sk.bones) {
    v1::Bone* pb = s->add_bones();
    pb->set_name(b.name);
    pb->set_id(b.id);
    pb->set_parent(b.parent);
    for (int c : b.children) pb->add_children(c);
    *pb->mutable_direction() = ToVec3(b.direction);
    pb->set_length(b.length);
    *pb->mutable_offset() = ToVec3(b.direction * b.length);
    *pb->mutable_axis_deg() = ToVec3(b.axis_deg);
    pb->set_axis_order(b.axis_order);
    for (mocap::Dof d : b.dofs) pb->add_dofs(ToProtoDof(d));
  }
  for (const mocap::Channel& ch : model.layout.joint_channels) {
    v1::Channel* pc = info.add_joint_channels();
    pc->set_bone(ch.bone);
    const std::string bone_name =
        ch.bone >= 0 && ch.bone < static_cast<int>(sk.bones.size()) ? sk.bones[ch.bone].name : "";
    pc->set_bone_name(bone_name);
    pc->set_dof(ToProtoDof(ch.dof));
    pc->set_name(absl::StrCat(bone_name, ".", std::string(mocap::DofName(ch.dof))));
  }
  const int num_joints = model.layout.num_joint_channels();
  for (int p = 0; p < data::kNumBodyParts; ++p) {
    v1::BodyPartInfo* bp = info.add_body_parts();
    const auto part = static_cast<data::BodyPart>(p);
    bp->set_part(ToProtoBodyPart(part));
    bp->set_name(data::BodyPartName(part));
    for (int f : model.layout.part_features[p]) {
      if (f < num_joints) bp->add_channel_indices(f);  // root-motion features are not channels
    }
  }
  info.set_fps(model.fps);
  for (const auto& c : model.controls) info.add_controls()->set_name(c.name);
  info.set_root_motion(model.layout.root_motion);
  for (const auto& clip : model.seed_clips) {
    v1::SeedClipInfo* sc = info.add_seed_clips();
    sc->set_name(clip.name);
    sc->set_label(clip.label);
    sc->set_num_frames(static_cast<int32_t>(clip.codes.cols()));
  }
  info.set_order(model.crbm.order);
  info.set_library_version(model.provenance.library_version);
  info.set_created_unix_seconds(model.provenance.created_unix_seconds);
  const model::GeneratorOptions generation = model::ModelGeneratorOptions(model);
  v1::GenerationDefaults* g = info.mutable_generation();
  g->set_feedback_noise(generation.feedback_noise);
  g->set_feedback_sampling(generation.feedback_sampling);
  g->set_gibbs_steps(generation.gibbs_steps);
  g->set_control_prior(generation.control_prior);
  g->set_transition_halflife_s(generation.transition_halflife_s);
  return info;
}

namespace {

// True if copying `b` over `a` would change nothing (the named and gait cases, which are what
// streams carry; a mix is always copied).
bool SameControl(const v1::Control& a, const v1::Control& b) {
  if (a.kind_case() != b.kind_case()) return false;
  switch (a.kind_case()) {
    case v1::Control::kNamed:
      return a.named() == b.named();
    case v1::Control::kGait:
      return a.gait() == b.gait();
    default:
      return false;
  }
}

}  // namespace

void ToProtoFrame(const model::Frame& frame, const ResolvedControl& control, double fps,
                  bool root_motion, int64_t server_time_unix_ns, v1::Frame* out) {
  out->set_index(frame.index);
  out->set_timestamp_ns(static_cast<int64_t>(std::llround(frame.index * 1e9 / fps)));
  out->set_server_time_unix_ns(server_time_unix_ns);
  // `out` is usually a reused frame (Session::EndStep): overwrite rather than Clear(), which
  // would free and reallocate the sub-messages and strings of every frame.
  if (!SameControl(out->control(), control.proto)) *out->mutable_control() = control.proto;
  out->clear_control_weights();  // keeps the elements for the add_ below
  for (const auto& [name, weight] : control.mix.weights) {
    v1::ControlWeight* w = out->add_control_weights();
    w->set_name(name);
    w->set_weight(weight);
  }
  out->mutable_joint_angles_deg()->Assign(frame.joint_angles_deg.begin(),
                                          frame.joint_angles_deg.end());
  if (root_motion) {
    *out->mutable_root()->mutable_position() = ToVec3(frame.root_position);
    out->mutable_root()->set_heading_deg(frame.root_heading_deg);
  } else {
    out->clear_root();
  }
  out->set_perturbed(false);
}

}  // namespace tdbn::server
