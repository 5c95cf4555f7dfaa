#include "core/io/model_proto.h"

#include <algorithm>
#include <cstdint>
#include <string>
#include <tuple>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace tdbn::io {
namespace {

// Local copy so that the file format needs no data-layer code.
constexpr const char* kPartNames[data::kNumBodyParts] = {"trunk", "left_arm", "right_arm",
                                                         "left_leg", "right_leg"};

using model::MatrixF;
using model::VectorF;

void ToProto(const MatrixF& m, tdbn::file::v1::Matrix* out) {
  out->set_rows(static_cast<uint32_t>(m.rows()));
  out->set_cols(static_cast<uint32_t>(m.cols()));
  out->mutable_data()->Assign(m.data(), m.data() + m.size());  // column-major, as stored
}

template <typename Field>
void ToRepeated(const VectorF& v, Field* out) {
  out->Assign(v.data(), v.data() + v.size());
}

void ToProto(const Eigen::Vector3d& v, tdbn::file::v1::Vector3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

tdbn::file::v1::Dof ToProto(mocap::Dof dof) {
  return static_cast<tdbn::file::v1::Dof>(static_cast<int>(dof) + 1);
}

absl::StatusOr<MatrixF> FromProto(const tdbn::file::v1::Matrix& m, const std::string& what) {
  const uint64_t expected = uint64_t{m.rows()} * uint64_t{m.cols()};
  if (static_cast<uint64_t>(m.data_size()) != expected) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": declared ", m.rows(), "x", m.cols(),
                                                   " but holds ", m.data_size(), " values"));
  }
  MatrixF out(m.rows(), m.cols());
  std::copy(m.data().begin(), m.data().end(), out.data());
  return out;
}

template <typename Field>
VectorF FromRepeated(const Field& f) {
  VectorF v(f.size());
  std::copy(f.begin(), f.end(), v.data());
  return v;
}

Eigen::Vector3d FromProto(const tdbn::file::v1::Vector3& v) { return {v.x(), v.y(), v.z()}; }

absl::StatusOr<mocap::Dof> FromProto(int dof, const std::string& what) {
  if (dof < tdbn::file::v1::DOF_TX || dof > tdbn::file::v1::DOF_RZ) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": unknown dof value ", dof));
  }
  return static_cast<mocap::Dof>(dof - 1);
}

}  // namespace

void ModelToProto(const model::Model& m, tdbn::file::v1::Model* p) {
  p->Clear();
  p->set_name(m.name);

  tdbn::file::v1::Skeleton* sk = p->mutable_skeleton();
  sk->set_name(m.skeleton.name);
  sk->set_mass(m.skeleton.mass);
  sk->set_length_unit(m.skeleton.length_unit);
  sk->set_degrees(m.skeleton.degrees);
  for (const mocap::Bone& bone : m.skeleton.bones) {
    tdbn::file::v1::Bone* b = sk->add_bones();
    b->set_name(bone.name);
    b->set_id(bone.id);
    ToProto(bone.direction, b->mutable_direction());
    b->set_length(bone.length);
    ToProto(bone.axis_deg, b->mutable_axis_deg());
    b->set_axis_order(bone.axis_order);
    for (mocap::Dof dof : bone.dofs) b->add_dofs(ToProto(dof));
    b->set_parent(bone.parent);
    for (int child : bone.children) b->add_children(child);
  }
  ToProto(m.skeleton.root_position, sk->mutable_root_position());
  ToProto(m.skeleton.root_orientation_deg, sk->mutable_root_orientation_deg());

  tdbn::file::v1::ChannelLayout* layout = p->mutable_layout();
  for (const mocap::Channel& channel : m.layout.joint_channels) {
    tdbn::file::v1::Channel* c = layout->add_joint_channels();
    c->set_bone(channel.bone);
    c->set_dof(ToProto(channel.dof));
  }
  for (const std::string& name : m.layout.feature_names) layout->add_feature_names(name);
  layout->set_root_motion(m.layout.root_motion);
  for (int part = 0; part < data::kNumBodyParts; ++part) {
    tdbn::file::v1::PartFeatures* pf = layout->add_part_features();
    pf->set_part(static_cast<tdbn::file::v1::BodyPart>(part + 1));
    pf->mutable_feature_indices()->Assign(m.layout.part_features[part].begin(),
                                          m.layout.part_features[part].end());
  }

  ToRepeated(m.normalizer.mean, p->mutable_normalizer()->mutable_mean());
  ToRepeated(m.normalizer.stddev, p->mutable_normalizer()->mutable_stddev());
  p->set_fps(m.fps);

  for (int part = 0; part < data::kNumBodyParts; ++part) {
    tdbn::file::v1::PartRbm* rbm = p->add_parts();
    rbm->set_part(static_cast<tdbn::file::v1::BodyPart>(part + 1));
    ToProto(m.parts[part].w, rbm->mutable_w());
    ToRepeated(m.parts[part].b, rbm->mutable_b());
    ToRepeated(m.parts[part].c, rbm->mutable_c());
    if (!m.decoders[part].tied() || m.decoders[part].b.size() != 0) {
      ToProto(m.decoders[part].w, rbm->mutable_decoder_w());
      ToRepeated(m.decoders[part].b, rbm->mutable_decoder_b());
    }
  }

  tdbn::file::v1::Crbm* crbm = p->mutable_crbm();
  crbm->set_order(m.crbm.order);
  crbm->set_num_control(m.crbm.num_control);
  crbm->set_num_free_hidden(m.crbm.num_free_hidden);
  ToProto(m.crbm.w, crbm->mutable_w());
  ToProto(m.crbm.a, crbm->mutable_a());
  ToProto(m.crbm.bp, crbm->mutable_b_past());
  ToRepeated(m.crbm.b, crbm->mutable_b());
  ToRepeated(m.crbm.c, crbm->mutable_c());

  for (const model::ControlDef& control : m.controls) {
    tdbn::file::v1::Control* c = p->add_controls();
    c->set_name(control.name);
    ToRepeated(control.pattern, c->mutable_pattern());
  }
  for (const model::Model::SeedClip& clip : m.seed_clips) {
    tdbn::file::v1::SeedClip* c = p->add_seed_clips();
    c->set_name(clip.name);
    c->set_label(clip.label);
    ToProto(clip.codes, c->mutable_codes());
  }
  for (const auto& [key, value] : m.hyper_parameters) (*p->mutable_hyper_parameters())[key] = value;

  tdbn::file::v1::Provenance* prov = p->mutable_provenance();
  for (const auto& [file, digest] : m.provenance.data_sha256) {
    (*prov->mutable_data_sha256())[file] = digest;
  }
  prov->set_seed(m.provenance.seed);
  prov->set_library_version(m.provenance.library_version);
  prov->set_recipe(m.provenance.recipe);
  prov->set_created_unix_seconds(m.provenance.created_unix_seconds);
}

absl::StatusOr<model::Model> ModelFromProto(const tdbn::file::v1::Model& p) {
  model::Model m;
  m.name = p.name();

  const tdbn::file::v1::Skeleton& sk = p.skeleton();
  m.skeleton.name = sk.name();
  m.skeleton.mass = sk.mass();
  m.skeleton.length_unit = sk.length_unit();
  m.skeleton.degrees = sk.degrees();
  m.skeleton.bones.reserve(sk.bones_size());
  for (int i = 0; i < sk.bones_size(); ++i) {
    const tdbn::file::v1::Bone& b = sk.bones(i);
    mocap::Bone bone;
    bone.name = b.name();
    bone.id = b.id();
    bone.direction = FromProto(b.direction());
    bone.length = b.length();
    bone.axis_deg = FromProto(b.axis_deg());
    bone.axis_order = b.axis_order();
    for (int dof : b.dofs()) {
      auto d = FromProto(dof, absl::StrCat("skeleton bone ", i, " (", b.name(), ")"));
      if (!d.ok()) return d.status();
      bone.dofs.push_back(*d);
    }
    bone.parent = b.parent();
    bone.children.assign(b.children().begin(), b.children().end());
    m.skeleton.bones.push_back(std::move(bone));
  }
  m.skeleton.root_position = FromProto(sk.root_position());
  m.skeleton.root_orientation_deg = FromProto(sk.root_orientation_deg());

  const tdbn::file::v1::ChannelLayout& layout = p.layout();
  for (int i = 0; i < layout.joint_channels_size(); ++i) {
    const tdbn::file::v1::Channel& c = layout.joint_channels(i);
    auto dof = FromProto(c.dof(), absl::StrCat("layout joint channel ", i));
    if (!dof.ok()) return dof.status();
    m.layout.joint_channels.push_back({c.bone(), *dof});
  }
  m.layout.feature_names.assign(layout.feature_names().begin(), layout.feature_names().end());
  m.layout.root_motion = layout.root_motion();
  if (layout.part_features_size() != data::kNumBodyParts) {
    return absl::InvalidArgumentError(absl::StrCat("layout has ", layout.part_features_size(),
                                                   " part feature lists, expected ",
                                                   data::kNumBodyParts));
  }
  for (int part = 0; part < data::kNumBodyParts; ++part) {
    const tdbn::file::v1::PartFeatures& pf = layout.part_features(part);
    if (pf.part() != part + 1) {
      return absl::InvalidArgumentError(absl::StrCat(
          "layout part feature list ", part, " is for part ", pf.part(), ", expected ", part + 1));
    }
    m.layout.part_features[part].assign(pf.feature_indices().begin(), pf.feature_indices().end());
  }

  m.normalizer.mean = FromRepeated(p.normalizer().mean());
  m.normalizer.stddev = FromRepeated(p.normalizer().stddev());
  m.fps = p.fps();

  if (p.parts_size() != data::kNumBodyParts) {
    return absl::InvalidArgumentError(
        absl::StrCat("model has ", p.parts_size(), " part RBMs, expected ", data::kNumBodyParts));
  }
  for (int part = 0; part < data::kNumBodyParts; ++part) {
    const tdbn::file::v1::PartRbm& rbm = p.parts(part);
    const std::string what = absl::StrCat("part RBM ", part, " (", kPartNames[part], ")");
    if (rbm.part() != part + 1) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, " is stored as part ", rbm.part(), ", expected ", part + 1));
    }
    auto w = FromProto(rbm.w(), what + " w");
    if (!w.ok()) return w.status();
    m.parts[part].w = *std::move(w);
    m.parts[part].b = FromRepeated(rbm.b());
    m.parts[part].c = FromRepeated(rbm.c());
    if (rbm.has_decoder_w() || rbm.decoder_b_size() > 0) {
      auto decoder_w = FromProto(rbm.decoder_w(), what + " decoder_w");
      if (!decoder_w.ok()) return decoder_w.status();
      m.decoders[part].w = *std::move(decoder_w);
      m.decoders[part].b = FromRepeated(rbm.decoder_b());
    }
  }

  const tdbn::file::v1::Crbm& crbm = p.crbm();
  m.crbm.order = crbm.order();
  m.crbm.num_control = crbm.num_control();
  m.crbm.num_free_hidden = crbm.num_free_hidden();
  for (auto [src, dst, what] :
       {std::tuple{&crbm.w(), &m.crbm.w, "crbm.w"}, std::tuple{&crbm.a(), &m.crbm.a, "crbm.a"},
        std::tuple{&crbm.b_past(), &m.crbm.bp, "crbm.b_past"}}) {
    auto matrix = FromProto(*src, what);
    if (!matrix.ok()) return matrix.status();
    *dst = *std::move(matrix);
  }
  m.crbm.b = FromRepeated(crbm.b());
  m.crbm.c = FromRepeated(crbm.c());

  for (const tdbn::file::v1::Control& c : p.controls()) {
    m.controls.push_back({c.name(), FromRepeated(c.pattern())});
  }
  for (const tdbn::file::v1::SeedClip& c : p.seed_clips()) {
    auto codes = FromProto(c.codes(), absl::StrCat("seed clip ", c.name(), " codes"));
    if (!codes.ok()) return codes.status();
    m.seed_clips.push_back({c.name(), c.label(), *std::move(codes)});
  }
  m.hyper_parameters.insert(p.hyper_parameters().begin(), p.hyper_parameters().end());

  const tdbn::file::v1::Provenance& prov = p.provenance();
  m.provenance.data_sha256.insert(prov.data_sha256().begin(), prov.data_sha256().end());
  m.provenance.seed = prov.seed();
  m.provenance.library_version = prov.library_version();
  m.provenance.recipe = prov.recipe();
  m.provenance.created_unix_seconds = prov.created_unix_seconds();
  return m;
}

}  // namespace tdbn::io
