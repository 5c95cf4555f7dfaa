#include "core/data/layout.h"

#include "core/mocap/asf.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace tdbn::data {
namespace {

using ::testing::HasSubstr;

mocap::Skeleton Load(const std::string& name) {
  absl::StatusOr<mocap::Skeleton> s = mocap::ReadAsfFile("data/cmu/" + name);
  EXPECT_TRUE(s.ok()) << s.status();
  return s.ok() ? *s : mocap::Skeleton();
}

TEST(LayoutTest, PaperLayoutHas59ChannelsIn5Parts) {
  const mocap::Skeleton s = Load("35.asf");
  absl::StatusOr<ChannelLayout> layout = MakeLayout(s, /*root_motion=*/false);
  ASSERT_TRUE(layout.ok()) << layout.status();
  EXPECT_EQ(layout->num_joint_channels(), 59);
  EXPECT_EQ(layout->num_features(), 59);
  const int expected[kNumBodyParts] = {21, 12, 12, 7, 7};
  std::vector<int> all;
  for (int p = 0; p < kNumBodyParts; ++p) {
    EXPECT_EQ(layout->part_features[p].size(), static_cast<size_t>(expected[p]))
        << BodyPartName(static_cast<BodyPart>(p));
    all.insert(all.end(), layout->part_features[p].begin(), layout->part_features[p].end());
  }
  std::sort(all.begin(), all.end());
  for (int i = 0; i < 59; ++i) EXPECT_EQ(all[i], i);  // every feature in exactly one part
  EXPECT_EQ(layout->feature_names[0], "root.rx");
  // Left-leg features are the l* leg bones.
  for (int f : layout->part_features[static_cast<int>(BodyPart::kLeftLeg)]) {
    EXPECT_EQ(layout->feature_names[f][0], 'l') << layout->feature_names[f];
  }
  // channel_index points at the same (bone, dof) in the skeleton's canonical channels.
  const std::vector<mocap::Channel> channels = s.Channels();
  for (int i = 0; i < 59; ++i) {
    EXPECT_EQ(channels[layout->channel_index[i]], layout->joint_channels[i]);
  }
}

TEST(LayoutTest, RootMotionAddsFourTrunkFeatures) {
  absl::StatusOr<ChannelLayout> layout = MakeLayout(Load("35.asf"), /*root_motion=*/true);
  ASSERT_TRUE(layout.ok());
  EXPECT_EQ(layout->num_features(), 63);
  EXPECT_EQ(layout->part_features[0].size(), 25u);
  EXPECT_EQ(layout->part_features[0].back(), 62);
  EXPECT_EQ(layout->feature_names[59], "root.forward_velocity");
  EXPECT_EQ(layout->feature_names[62], "root.height");
}

TEST(LayoutTest, Subject13IsCompatibleWith35AndRenamedBonesAreNot) {
  const mocap::Skeleton a = Load("35.asf");
  mocap::Skeleton b = Load("13.asf");
  EXPECT_TRUE(CheckCompatible(a, b).ok());
  b.bones[3].name = "lknee";
  EXPECT_FALSE(CheckCompatible(a, b).ok());
  absl::StatusOr<ChannelLayout> bad = MakeLayout(b, false);
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("'lknee'"));
  b.bones.pop_back();
  EXPECT_FALSE(CheckCompatible(a, b).ok());
}

TEST(LayoutTest, HandBonesAreTheHandsFingersAndThumbsOfEitherSide) {
  for (const char* bone : {"lhand", "rhand", "lfingers", "rfingers", "lthumb", "rthumb"}) {
    EXPECT_TRUE(IsHandBone(bone)) << bone;
  }
  for (const char* bone : {"lwrist", "rradius", "head", "hand", "xhand", "lhandle", ""}) {
    EXPECT_FALSE(IsHandBone(bone)) << bone;
  }
}

}  // namespace
}  // namespace tdbn::data
