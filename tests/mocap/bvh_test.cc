#include "core/mocap/bvh.h"

#include <cmath>
#include <cstdio>

#include "absl/strings/str_replace.h"
#include "core/mocap/amc.h"
#include "core/mocap/asf.h"
#include "core/mocap/fk.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace tdbn::mocap {
namespace {

using ::testing::HasSubstr;

class BvhTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<Skeleton> s = ReadAsfFile("data/cmu/35.asf");
    ASSERT_TRUE(s.ok());
    skeleton_ = *s;
    absl::StatusOr<Motion> m = ReadAmcFile("data/cmu/35_01.amc", skeleton_);
    ASSERT_TRUE(m.ok());
    motion_ = *m;
  }

  // Max distance between AMC FK and BVH FK over all frames, joints (bone starts) and end sites.
  double MaxPoseError(const BvhClip& clip, double scale) {
    Kinematics fk(skeleton_);
    Pose pose;
    std::vector<Eigen::Vector3d> joints, ends;
    double worst = 0;
    for (int f = 0; f < motion_.num_frames(); ++f) {
      fk.Compute(motion_.frames.row(f).data(), &pose);
      BvhForwardKinematics(clip, f, &joints, &ends);
      for (size_t j = 0; j < clip.joints.size(); ++j) {
        const int b = skeleton_.FindBone(clip.joints[j].name);
        EXPECT_GE(b, 0);
        worst = std::max(worst, (joints[j] - scale * pose.start[b]).norm());
        if (clip.joints[j].end_site) {
          worst = std::max(worst, (ends[j] - scale * pose.end[b]).norm());
        }
      }
    }
    return worst;
  }

  Skeleton skeleton_;
  Motion motion_;
};

TEST_F(BvhTest, RoundTripOf35_01MatchesAmcPosesFrameByFrame) {
  absl::StatusOr<std::string> text = FormatBvh(skeleton_, motion_);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<BvhClip> clip = ParseBvh(*text, "35_01.bvh");
  ASSERT_TRUE(clip.ok()) << clip.status();
  EXPECT_EQ(clip->joints.size(), skeleton_.bones.size());
  EXPECT_EQ(clip->frames.rows(), motion_.num_frames());
  EXPECT_EQ(clip->num_channels(), 6 + 3 * 30);
  EXPECT_NEAR(clip->frame_time, 1.0 / 120.0, 1e-9);
  int end_sites = 0;
  for (const BvhJoint& j : clip->joints) end_sites += j.end_site ? 1 : 0;
  EXPECT_EQ(end_sites, 7);  // toes, fingers and thumbs on each side, and the head
  const double err = MaxPoseError(*clip, 1.0);
  std::printf("35_01 AMC vs BVH: max joint position error %.2e units\n", err);
  EXPECT_LT(err, 1e-3);
}

TEST_F(BvhTest, ScaleMultipliesAllPositions) {
  const double cm = 2.54 / 0.45;  // CMU: 1 unit = 1/0.45 inch
  absl::StatusOr<std::string> text = FormatBvh(skeleton_, motion_, {.scale = cm});
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<BvhClip> clip = ParseBvh(*text, "s.bvh");
  ASSERT_TRUE(clip.ok());
  EXPECT_LT(MaxPoseError(*clip, cm), 1e-3);
}

// ParseBvh refuses values beyond 1e7, so FormatBvh refuses to write them rather than produce a
// file no reader here opens.
TEST_F(BvhTest, ValuesBeyondWhatParseBvhReadsAreRefused) {
  auto expect = [](const absl::StatusOr<std::string>& text, const std::string& what) {
    EXPECT_EQ(text.status().code(), absl::StatusCode::kInvalidArgument) << text.status();
    EXPECT_THAT(std::string(text.status().message()), HasSubstr(what)) << text.status();
  };
  Motion far = motion_;
  far.frames(5, 0) = 2e6;  // root tx
  ASSERT_TRUE(FormatBvh(skeleton_, far).ok());
  ASSERT_TRUE(ParseBvh(*FormatBvh(skeleton_, far), "far.bvh").ok());
  expect(FormatBvh(skeleton_, far, {.scale = 10}),
         "frame 5 joint 'root' Xposition is 2e+07 at scale 10");
  Skeleton moved = skeleton_;
  moved.root_position = Eigen::Vector3d(0, 0, 9e6);
  far.frames(7, 2) = 2e6;  // root tz
  expect(FormatBvh(moved, far), "frame 7 joint 'root' Zposition");
  expect(FormatBvh(skeleton_, motion_, {.scale = 1e7}), "OFFSET");
  far.frames(3, 1) = std::nan("");
  expect(FormatBvh(skeleton_, far), "frame 3 joint 'root' Yposition is nan");
  Motion still = motion_;
  still.fps = 0;
  expect(FormatBvh(skeleton_, still), "frame rate 0");
}

TEST_F(BvhTest, RotationCurvesAreContinuous) {
  absl::StatusOr<std::string> text = FormatBvh(skeleton_, motion_);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<BvhClip> clip = ParseBvh(*text, "c.bvh");
  ASSERT_TRUE(clip.ok());
  double worst = 0;
  for (int f = 1; f < clip->frames.rows(); ++f) {
    worst = std::max(
        worst,
        (clip->frames.row(f).tail(93) - clip->frames.row(f - 1).tail(93)).cwiseAbs().maxCoeff());
  }
  // A wrap or a switch of Euler branch would jump by 180-360 degrees; the capture's own fastest
  // joint (the toes, at heel strike) turns about 25 degrees in one frame at 120 fps.
  EXPECT_LT(worst, 60.0);
}

constexpr char kBvh[] =
    "HIERARCHY\n"                                                                 // 1
    "ROOT hips\n"                                                                 // 2
    "{\n"                                                                         // 3
    "  OFFSET 0 0 0\n"                                                            // 4
    "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"  // 5
    "  JOINT knee\n"                                                              // 6
    "  {\n"                                                                       // 7
    "    OFFSET 0 -2 0\n"                                                         // 8
    "    CHANNELS 3 Zrotation Xrotation Yrotation\n"                              // 9
    "    End Site\n"                                                              // 10
    "    {\n"                                                                     // 11
    "      OFFSET 0 -3 0\n"                                                       // 12
    "    }\n"                                                                     // 13
    "  }\n"                                                                       // 14
    "}\n"                                                                         // 15
    "MOTION\n"                                                                    // 16
    "Frames: 2\n"                                                                 // 17
    "Frame Time: 0.025\n"                                                         // 18
    "1 2 3 0 0 0 0 0 0\n"                                                         // 19
    "1 2 3 0 0 0 0 90 0\n";                                                       // 20

TEST(BvhParseTest, HandCheckedKinematics) {
  absl::StatusOr<BvhClip> clip = ParseBvh(kBvh, "k.bvh");
  ASSERT_TRUE(clip.ok()) << clip.status();
  std::vector<Eigen::Vector3d> joints, ends;
  BvhForwardKinematics(*clip, 0, &joints, &ends);
  EXPECT_NEAR((ends[1] - Eigen::Vector3d(1, -3, 3)).norm(), 0, 1e-12);
  BvhForwardKinematics(*clip, 1, &joints, &ends);  // knee Xrotation 90: (0,-3,0) → (0,0,-3)
  EXPECT_NEAR((joints[1] - Eigen::Vector3d(1, 0, 3)).norm(), 0, 1e-12);
  EXPECT_NEAR((ends[1] - Eigen::Vector3d(1, 0, 0)).norm(), 0, 1e-12);
}

TEST(BvhParseTest, BrokenInputs) {
  auto edited = [](const std::string& from, const std::string& to) {
    return ParseBvh(absl::StrReplaceAll(kBvh, {{from, to}}), "b.bvh").status();
  };
  auto expect = [](const absl::Status& s, const std::string& where, const std::string& what) {
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
    EXPECT_THAT(std::string(s.message()), HasSubstr(where)) << s;
    EXPECT_THAT(std::string(s.message()), HasSubstr(what)) << s;
  };
  expect(ParseBvh("", "b.bvh").status(), "b.bvh:1:", "empty file");
  expect(edited("Frames: 2", "Frames: 3"), "b.bvh:", "2 frames, header says 3");
  expect(edited("Frames: 2", "Frames: 1"), "b.bvh:20:", "more than 1 frames");
  expect(edited("0 90 0\n", "0 90\n"), "b.bvh:20:", "8 values, expected 9");
  expect(edited("0 90 0\n", "0 nan 0\n"), "b.bvh:20:", "bad value 'nan'");
  expect(edited("0 90 0\n", "0 1e308 0\n"), "b.bvh:20:", "bad value");
  expect(edited("Zrotation Xrotation Yrotation", "Zrotation Wrotation Yrotation"),
         "b.bvh:5:", "channel name");
  expect(edited("  }\n}\n", "  }\n"), "b.bvh:", "MOTION before the hierarchy was closed");
  expect(edited("OFFSET 0 -2 0", "OFFSET 0 -2"), "b.bvh:9:", "OFFSET needs 3");
  expect(edited("Frame Time: 0.025", "Frame Time: 0"), "b.bvh:18:", "bad frame time");
  expect(edited("Frames: 2", "Frames: 99999999999"), "b.bvh:17:", "bad frame count");
  expect(edited("MOTION\n", ""), "b.bvh:16:", "text after the root joint's closing brace");
  expect(edited("1 2 3 0 0 0 0 90 0\n", ""), "b.bvh:", "1 frames, header says 2");
}

// The hierarchy is checked as it is read: junk is reported where it starts, without tokenising
// the rest of the file first (a 50 MB junk hierarchy took 854 MB and 3.6 s to say ':5:'). The
// over-long line after the junk would be the first error if everything were read ahead.
TEST(BvhParseTest, JunkHierarchyIsReportedBeforeTheRestIsRead) {
  const std::string text = "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\nx x x\n" +
                           std::string(2 << 20, 'x') + "\n}\nMOTION\nFrames: 0\nFrame Time: 1\n";
  const absl::Status s = ParseBvh(text, "j.bvh").status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("j.bvh:5: unexpected 'x'")) << s;
  // A refused line inside the hierarchy is still reported as such.
  const absl::Status long_line =
      ParseBvh("HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n" + std::string(2 << 20, ' ') + "}\n", "j.bvh")
          .status();
  EXPECT_THAT(std::string(long_line.message()), HasSubstr("j.bvh:5: line longer than"))
      << long_line;
}

}  // namespace
}  // namespace tdbn::mocap
