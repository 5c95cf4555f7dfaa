#include "client/frame_copy.h"

namespace tdbn {
namespace {

void OverwriteWeights(const google::protobuf::RepeatedPtrField<v1::ControlWeight>& src,
                      google::protobuf::RepeatedPtrField<v1::ControlWeight>* dst) {
  while (dst->size() > src.size()) dst->RemoveLast();  // keeps the element for a later Add
  for (int i = 0; i < src.size(); ++i) {
    v1::ControlWeight* w = i < dst->size() ? dst->Mutable(i) : dst->Add();
    w->set_name(src.Get(i).name());  // assigns into the string's existing capacity
    w->set_weight(src.Get(i).weight());
  }
}

bool SameWeights(const google::protobuf::RepeatedPtrField<v1::ControlWeight>& a,
                 const google::protobuf::RepeatedPtrField<v1::ControlWeight>& b) {
  if (a.size() != b.size()) return false;
  for (int i = 0; i < a.size(); ++i) {
    if (a.Get(i).name() != b.Get(i).name() || a.Get(i).weight() != b.Get(i).weight()) {
      return false;
    }
  }
  return true;
}

void OverwriteControl(const v1::Control& src, v1::Control* dst) {
  switch (src.kind_case()) {
    case v1::Control::kNamed:
      if (dst->kind_case() != v1::Control::kNamed || dst->named() != src.named()) {
        dst->set_named(src.named());
      }
      return;
    case v1::Control::kGait:
      dst->set_gait(src.gait());
      return;
    case v1::Control::kMix:
      if (dst->kind_case() != v1::Control::kMix ||
          !SameWeights(dst->mix().weights(), src.mix().weights())) {
        OverwriteWeights(src.mix().weights(), dst->mutable_mix()->mutable_weights());
      }
      return;
    case v1::Control::KIND_NOT_SET:
      dst->clear_kind();
      return;
  }
}

}  // namespace

void OverwriteFrame(const v1::Frame& src, v1::Frame* dst) {
  dst->set_index(src.index());
  dst->set_timestamp_ns(src.timestamp_ns());
  dst->set_server_time_unix_ns(src.server_time_unix_ns());
  if (src.has_control()) {
    OverwriteControl(src.control(), dst->mutable_control());
  } else {
    dst->clear_control();
  }
  OverwriteWeights(src.control_weights(), dst->mutable_control_weights());
  *dst->mutable_joint_angles_deg() = src.joint_angles_deg();  // within the existing capacity
  if (src.has_root()) {
    v1::RootMotion* root = dst->mutable_root();
    if (src.root().has_position()) {
      v1::Vec3* p = root->mutable_position();
      p->set_x(src.root().position().x());
      p->set_y(src.root().position().y());
      p->set_z(src.root().position().z());
    } else {
      root->clear_position();
    }
    root->set_heading_deg(src.root().heading_deg());
  } else {
    dst->clear_root();
  }
  dst->set_perturbed(src.perturbed());
}

}  // namespace tdbn
