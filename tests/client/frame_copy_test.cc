// OverwriteFrame leaves the reused frame equal to the source whatever it held before (every
// combination of control kind, weights, root and none), covers every field of Frame and of the
// messages inside it (so a field added to the proto fails here until it is copied), and keeps
// the reused frame's sub-messages instead of reallocating them.
#include "client/frame_copy.h"

#include <set>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace tdbn {
namespace {

std::vector<v1::Frame> Variety() {
  std::vector<v1::Frame> out;
  for (int kind = 0; kind < 4; ++kind) {
    for (int weights = 0; weights < 3; ++weights) {
      for (int root = 0; root < 3; ++root) {
        v1::Frame f;
        f.set_index(kind * 100 + weights * 10 + root);
        f.set_timestamp_ns(f.index() * 25000000);
        f.set_server_time_unix_ns(1700000000000000000 + f.index());
        if (kind == 1) f.mutable_control()->set_named(weights ? "run" : "walk");
        if (kind == 2) f.mutable_control()->set_gait(0.25f * weights);
        if (kind == 3) {
          for (int w = 0; w <= weights; ++w) {
            v1::ControlWeight* cw = f.mutable_control()->mutable_mix()->add_weights();
            cw->set_name(w ? "run" : "walk");
            cw->set_weight(0.5f + 0.1f * w);
          }
        }
        for (int w = 0; w < weights; ++w) {
          v1::ControlWeight* cw = f.add_control_weights();
          cw->set_name(w ? "bend" : "walk");
          cw->set_weight(1.0f / (w + 1));
        }
        for (int c = 0; c < 59 - 5 * weights; ++c) f.add_joint_angles_deg(0.5f * c - kind);
        if (root >= 1) f.mutable_root()->set_heading_deg(10.0 * root);
        if (root == 2) {
          f.mutable_root()->mutable_position()->set_x(1);
          f.mutable_root()->mutable_position()->set_y(-2);
          f.mutable_root()->mutable_position()->set_z(3.5);
        }
        f.set_perturbed(root == 1);
        out.push_back(f);
      }
    }
  }
  return out;
}

TEST(FrameCopyTest, TheReusedFrameEqualsTheSourceWhateverItHeldBefore) {
  const std::vector<v1::Frame> frames = Variety();
  for (const v1::Frame& before : frames) {
    for (const v1::Frame& src : frames) {
      v1::Frame dst = before;
      OverwriteFrame(src, &dst);
      ASSERT_EQ(dst.SerializeAsString(), src.SerializeAsString())
          << "before " << before.ShortDebugString() << "\nsource " << src.ShortDebugString();
    }
  }
}

// The fields OverwriteFrame copies, message by message; a field the proto gains is not among them.
TEST(FrameCopyTest, EveryFieldOfTheFrameMessagesIsCopied) {
  const std::vector<std::pair<const google::protobuf::Descriptor*, std::set<std::string>>> copied =
      {{v1::Frame::descriptor(),
        {"index", "timestamp_ns", "server_time_unix_ns", "control", "control_weights",
         "joint_angles_deg", "root", "perturbed"}},
       {v1::Control::descriptor(), {"named", "gait", "mix"}},
       {v1::ControlMix::descriptor(), {"weights"}},
       {v1::ControlWeight::descriptor(), {"name", "weight"}},
       {v1::RootMotion::descriptor(), {"position", "heading_deg"}},
       {v1::Vec3::descriptor(), {"x", "y", "z"}}};
  for (const auto& [descriptor, names] : copied) {
    std::set<std::string> fields;
    for (int i = 0; i < descriptor->field_count(); ++i) fields.insert(descriptor->field(i)->name());
    EXPECT_EQ(fields, names) << descriptor->full_name() << " has fields OverwriteFrame ignores";
  }
}

TEST(FrameCopyTest, SubMessagesAreKeptNotReallocated) {
  const std::vector<v1::Frame> frames = Variety();
  const v1::Frame& a = frames[3 * 9 + 2 * 3 + 2];  // a mix, two weights, a full root
  v1::Frame b = a;
  b.set_index(b.index() + 1);
  b.mutable_root()->mutable_position()->set_x(9);
  b.mutable_control_weights(0)->set_weight(0.125f);
  v1::Frame dst = a;
  const void* control = &dst.control();
  const void* root = &dst.root();
  const void* position = &dst.root().position();
  const void* weight = &dst.control_weights(0);
  const float* angles = dst.joint_angles_deg().data();
  OverwriteFrame(b, &dst);
  EXPECT_EQ(dst.SerializeAsString(), b.SerializeAsString());
  EXPECT_EQ(&dst.control(), control);
  EXPECT_EQ(&dst.root(), root);
  EXPECT_EQ(&dst.root().position(), position);
  EXPECT_EQ(&dst.control_weights(0), weight);
  EXPECT_EQ(dst.joint_angles_deg().data(), angles);
}

}  // namespace
}  // namespace tdbn
