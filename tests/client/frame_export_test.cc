#include "client/frame_export.h"

#include <cmath>

#include "absl/strings/str_split.h"
#include "client/motion_client.h"
#include "core/mocap/asf.h"
#include "core/mocap/bvh.h"
#include "core/mocap/rotation.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace tdbn::client {
namespace {

v1::Dof ToProtoDof(mocap::Dof dof) {
  return static_cast<v1::Dof>(static_cast<int>(dof) + 1);  // kTx.. -> DOF_TX..
}

// What GetModel returns for a model trained on `skeleton`: every channel but the root translation.
v1::ModelInfo ModelFor(const mocap::Skeleton& skeleton, bool root_motion) {
  v1::ModelInfo info;
  info.set_name("test");
  info.set_fps(40);
  info.set_root_motion(root_motion);
  v1::Skeleton* s = info.mutable_skeleton();
  s->set_name(skeleton.name);
  s->set_length_unit(skeleton.length_unit);
  s->set_mass(skeleton.mass);
  s->mutable_root_position()->set_x(skeleton.root_position.x());
  s->mutable_root_position()->set_y(skeleton.root_position.y());
  s->mutable_root_position()->set_z(skeleton.root_position.z());
  for (const mocap::Bone& b : skeleton.bones) {
    v1::Bone* p = s->add_bones();
    p->set_name(b.name);
    p->set_id(b.id);
    p->set_parent(b.parent);
    for (int c : b.children) p->add_children(c);
    p->mutable_direction()->set_x(b.direction.x());
    p->mutable_direction()->set_y(b.direction.y());
    p->mutable_direction()->set_z(b.direction.z());
    p->set_length(b.length);
    p->mutable_axis_deg()->set_x(b.axis_deg.x());
    p->mutable_axis_deg()->set_y(b.axis_deg.y());
    p->mutable_axis_deg()->set_z(b.axis_deg.z());
    p->set_axis_order(b.axis_order);
    for (mocap::Dof d : b.dofs) p->add_dofs(ToProtoDof(d));
  }
  for (const mocap::Channel& c : skeleton.Channels()) {
    if (c.bone == 0 && !mocap::IsRotation(c.dof)) continue;
    v1::Channel* ch = info.add_joint_channels();
    ch->set_bone(c.bone);
    ch->set_bone_name(skeleton.bones[c.bone].name);
    ch->set_dof(ToProtoDof(c.dof));
    ch->set_name(skeleton.bones[c.bone].name + "." + std::string(mocap::DofName(c.dof)));
  }
  return info;
}

std::vector<v1::Frame> MakeFrames(const v1::ModelInfo& model, int n) {
  std::vector<v1::Frame> frames;
  for (int i = 0; i < n; ++i) {
    v1::Frame f;
    f.set_index(i);
    f.set_timestamp_ns(static_cast<int64_t>(i * 1e9 / model.fps()));
    f.mutable_control()->set_named(i < n / 2 ? "walk" : "run");
    for (int j = 0; j < model.joint_channels_size(); ++j) {
      f.add_joint_angles_deg(static_cast<float>(10 * std::sin(0.1 * i + j)));
    }
    if (model.root_motion()) {
      f.mutable_root()->mutable_position()->set_x(0.5 * i);
      f.mutable_root()->mutable_position()->set_y(17);
      f.mutable_root()->set_heading_deg(3.0 * i);
    }
    frames.push_back(std::move(f));
  }
  return frames;
}

class FrameExportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<mocap::Skeleton> s = mocap::ReadAsfFile("data/cmu/35.asf");
    ASSERT_TRUE(s.ok()) << s.status();
    skeleton_ = *s;
  }
  mocap::Skeleton skeleton_;
};

TEST_F(FrameExportTest, SkeletonRoundTripsThroughProto) {
  v1::ModelInfo model = ModelFor(skeleton_, false);
  EXPECT_EQ(model.joint_channels_size(), 59);
  absl::StatusOr<mocap::Skeleton> back = SkeletonFromProto(model.skeleton());
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->bones.size(), skeleton_.bones.size());
  EXPECT_EQ(back->Channels(), skeleton_.Channels());
  for (size_t i = 0; i < skeleton_.bones.size(); ++i) {
    EXPECT_EQ(back->bones[i].name, skeleton_.bones[i].name);
    EXPECT_EQ(back->bones[i].children, skeleton_.bones[i].children);
    EXPECT_TRUE(back->bones[i].direction.isApprox(skeleton_.bones[i].direction));
  }
}

// An ASF lists bones in :bonedata order, which need not put a parent first.
TEST_F(FrameExportTest, ABoneMayComeBeforeItsParent) {
  v1::Skeleton proto;
  for (auto [name, parent] : {std::pair{"root", -1}, {"hand", 2}, {"arm", 0}}) {
    v1::Bone* bone = proto.add_bones();
    bone->set_name(name);
    bone->set_parent(parent);
    bone->set_length(1);
  }
  absl::StatusOr<mocap::Skeleton> s = SkeletonFromProto(proto);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->bones[0].children, std::vector<int>{2});
  EXPECT_EQ(s->bones[2].children, std::vector<int>{1});
  EXPECT_TRUE(s->bones[1].children.empty());
}

TEST_F(FrameExportTest, RejectsBrokenSkeletons) {
  v1::ModelInfo model = ModelFor(skeleton_, false);
  v1::Skeleton bad = model.skeleton();
  bad.mutable_bones(3)->set_parent(99);
  EXPECT_THAT(SkeletonFromProto(bad).status().message(), ::testing::HasSubstr("bad parent"));
  bad = model.skeleton();
  bad.mutable_bones(3)->set_parent(3);
  EXPECT_THAT(SkeletonFromProto(bad).status().message(), ::testing::HasSubstr("bad parent"));
  bad = model.skeleton();
  bad.mutable_bones(1)->set_parent(2);  // bone 2's parent is bone 1
  EXPECT_THAT(SkeletonFromProto(bad).status().message(), ::testing::HasSubstr("cycle"));
  bad = model.skeleton();
  bad.mutable_bones(2)->add_dofs(v1::DOF_UNSPECIFIED);
  EXPECT_FALSE(SkeletonFromProto(bad).ok());
  bad = model.skeleton();
  bad.mutable_bones(2)->set_length(std::nan(""));
  EXPECT_FALSE(SkeletonFromProto(bad).ok());
  EXPECT_FALSE(SkeletonFromProto(v1::Skeleton()).ok());
  // A model whose joint channels miss one of the skeleton's channels cannot be exported.
  v1::ModelInfo missing = model;
  missing.mutable_joint_channels()->RemoveLast();
  EXPECT_FALSE(ChannelMapper::Create(missing).ok());
}

TEST_F(FrameExportTest, ChannelsComeFromTheirJointAngles) {
  v1::ModelInfo model = ModelFor(skeleton_, false);
  std::vector<v1::Frame> frames = MakeFrames(model, 5);
  absl::StatusOr<mocap::Motion> motion = FramesToMotion(model, frames);
  ASSERT_TRUE(motion.ok()) << motion.status();
  ASSERT_EQ(motion->frames.cols(), 62);
  const std::vector<mocap::Channel> channels = skeleton_.Channels();
  for (int i = 0; i < 5; ++i) {
    int joint = 0;
    for (int c = 0; c < 62; ++c) {
      if (channels[c].bone == 0 && !mocap::IsRotation(channels[c].dof)) {
        EXPECT_DOUBLE_EQ(motion->frames(i, c), 0.0);  // rest position of 35.asf
        continue;
      }
      EXPECT_FLOAT_EQ(motion->frames(i, c), frames[i].joint_angles_deg(joint++));
    }
  }
  frames[2].add_joint_angles_deg(1);
  EXPECT_FALSE(FramesToMotion(model, frames).ok());
}

TEST_F(FrameExportTest, RootMotionComposesHeading) {
  v1::ModelInfo model = ModelFor(skeleton_, true);
  std::vector<v1::Frame> frames = MakeFrames(model, 30);
  absl::StatusOr<mocap::Motion> motion = FramesToMotion(model, frames);
  ASSERT_TRUE(motion.ok()) << motion.status();
  const std::array<int, 3> axes = {0, 1, 2};  // 35.asf root order: rx ry rz
  for (int i = 0; i < 30; ++i) {
    EXPECT_DOUBLE_EQ(motion->frames(i, 0), 0.5 * i);  // tx
    EXPECT_DOUBLE_EQ(motion->frames(i, 1), 17.0);     // ty
    // The absolute root rotation equals heading yaw applied after the relative rotation.
    std::array<double, 3> relative = {frames[i].joint_angles_deg(0), frames[i].joint_angles_deg(1),
                                      frames[i].joint_angles_deg(2)};
    std::array<double, 3> absolute = {motion->frames(i, 3), motion->frames(i, 4),
                                      motion->frames(i, 5)};
    Eigen::Matrix3d expected =
        mocap::AxisRotation(1, 3.0 * i) * mocap::EulerRotation(axes, relative);
    EXPECT_TRUE(mocap::EulerRotation(axes, absolute).isApprox(expected, 1e-9)) << i;
  }
}

TEST_F(FrameExportTest, CsvHasNamedColumnsAndOneRowPerFrame) {
  v1::ModelInfo model = ModelFor(skeleton_, false);
  std::vector<v1::Frame> frames = MakeFrames(model, 8);
  std::vector<std::string> lines =
      absl::StrSplit(FormatFramesCsv(model, frames), '\n', absl::SkipEmpty());
  ASSERT_EQ(lines.size(), 9u);
  std::vector<std::string> header = absl::StrSplit(lines[0], ',');
  ASSERT_EQ(header.size(), 3u + 59u);
  EXPECT_EQ(header[0], "index");
  EXPECT_EQ(header[2], "control");
  EXPECT_EQ(header[3], "root.rx");
  EXPECT_EQ(header[6], "lfemur.rx");  // 35.asf: lhipjoint has no dofs
  std::vector<std::string> row = absl::StrSplit(lines[8], ',');
  EXPECT_EQ(row.size(), header.size());
  EXPECT_EQ(row[0], "7");
  EXPECT_EQ(row[1], "0.175000");
  EXPECT_EQ(row[2], "run");
  EXPECT_NEAR(std::stod(row[3]), frames[7].joint_angles_deg(0), 1e-4);
}

TEST_F(FrameExportTest, BvhFromFramesReadsBack) {
  v1::ModelInfo model = ModelFor(skeleton_, true);
  std::vector<v1::Frame> frames = MakeFrames(model, 12);
  absl::StatusOr<mocap::Motion> motion = FramesToMotion(model, frames);
  ASSERT_TRUE(motion.ok());
  mocap::BvhWriteOptions options;
  options.scale = BvhScaleCentimetres(skeleton_);
  absl::StatusOr<std::string> text = mocap::FormatBvh(skeleton_, *motion, options);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<mocap::BvhClip> clip = mocap::ParseBvh(*text, "test.bvh");
  ASSERT_TRUE(clip.ok()) << clip.status();
  EXPECT_EQ(clip->frames.rows(), 12);
  EXPECT_NEAR(clip->frame_time, 1.0 / 40, 1e-6);
  ASSERT_EQ(clip->joints.size(), skeleton_.bones.size());
  EXPECT_EQ(clip->joints[0].name, "root");
  // Root positions are carried through (scaled to centimetres).
  EXPECT_NEAR(clip->frames(11, 0), 0.5 * 11 * options.scale, 1e-3);
}

}  // namespace
}  // namespace tdbn::client
