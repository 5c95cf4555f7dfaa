#include "core/mocap/fk.h"

#include <random>

#include "core/mocap/amc.h"
#include "core/mocap/asf.h"
#include "core/mocap/rotation.h"
#include "gtest/gtest.h"

namespace tdbn::mocap {
namespace {

// root → thigh (down, 2) → shin (down or along an axis frame, 3) → toe (forward, 1, no dofs).
std::string Asf(const std::string& shin_direction, const std::string& shin_axis,
                const std::string& thigh_dofs = "rx ry rz") {
  return ":root\n order TX TY TZ RX RY RZ\n axis XYZ\n position 0 0 0\n orientation 0 0 0\n"
         ":bonedata\n"
         " begin\n id 1\n name thigh\n direction 0 -1 0\n length 2\n axis 0 0 0 XYZ\n dof " +
         thigh_dofs +
         "\n end\n"
         " begin\n id 2\n name shin\n direction " +
         shin_direction + "\n length 3\n axis " + shin_axis +
         " XYZ\n dof rx\n end\n"
         " begin\n id 3\n name toe\n direction 0 0 1\n length 1\n axis 0 0 0 XYZ\n end\n"
         ":hierarchy\n begin\n root thigh\n thigh shin\n shin toe\n end\n";
}

void ExpectNear(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  EXPECT_NEAR((a - b).norm(), 0.0, 1e-9) << a.transpose() << " vs " << b.transpose();
}

TEST(FkTest, RestPoseIsSumOfOffsets) {
  absl::StatusOr<Skeleton> s = ParseAsf(Asf("0 -1 0", "0 0 0"), "t.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  Kinematics fk(*s);
  Pose pose;
  std::vector<double> ch(s->NumChannels(), 0.0);
  fk.Compute(ch.data(), &pose);
  ExpectNear(pose.end[1], {0, -2, 0});
  ExpectNear(pose.end[2], {0, -5, 0});
  ExpectNear(pose.start[3], {0, -5, 0});
  ExpectNear(pose.end[3], {0, -5, 1});
}

TEST(FkTest, NinetyDegreeKneeBend) {
  absl::StatusOr<Skeleton> s = ParseAsf(Asf("0 -1 0", "0 0 0"), "t.asf");
  ASSERT_TRUE(s.ok());
  Kinematics fk(*s);
  Pose pose;
  std::vector<double> ch(s->NumChannels(), 0.0);
  ch[9] = 90;  // shin rx: Rx(90) (0,-1,0) = (0,0,-1); the toe (0,0,1) turns to (0,-1,0)
  fk.Compute(ch.data(), &pose);
  ExpectNear(pose.end[1], {0, -2, 0});
  ExpectNear(pose.end[2], {0, -2, -3});
  ExpectNear(pose.end[3], {0, -3, -3});
}

TEST(FkTest, AxisFrameTurnsTheDofAxis) {
  // axis 0 0 90: C = Rz(90), so the shin's rx turns about C x = world y. Ry(90) (1,0,0) = (0,0,-1).
  absl::StatusOr<Skeleton> s = ParseAsf(Asf("1 0 0", "0 0 90"), "t.asf");
  ASSERT_TRUE(s.ok());
  Kinematics fk(*s);
  Pose pose;
  std::vector<double> ch(s->NumChannels(), 0.0);
  ch[9] = 90;
  fk.Compute(ch.data(), &pose);
  ExpectNear(pose.end[2], {0, -2, -3});
}

TEST(FkTest, DofOrderRotatesAboutFirstLetterFirst) {
  absl::StatusOr<Skeleton> s = ParseAsf(Asf("0 -1 0", "0 0 0"), "t.asf");
  ASSERT_TRUE(s.ok());
  Kinematics fk(*s);
  Pose pose;
  std::vector<double> ch(s->NumChannels(), 0.0);
  ch[6] = 90;  // thigh rx
  ch[7] = 90;  // thigh ry: Ry(90) Rx(90) (0,-1,0) = Ry(90) (0,0,-1) = (-1,0,0)
  fk.Compute(ch.data(), &pose);
  ExpectNear(pose.end[1], {-2, 0, 0});
  // dofs listed "ry rx": M = Rx(90) Ry(90): (0,-1,0) → (0,-1,0) → (0,0,-1).
  absl::StatusOr<Skeleton> s2 = ParseAsf(Asf("0 -1 0", "0 0 0", "ry rx"), "t.asf");
  ASSERT_TRUE(s2.ok());
  Kinematics fk2(*s2);
  std::vector<double> ch2(s2->NumChannels(), 0.0);
  ch2[6] = 90, ch2[7] = 90;
  fk2.Compute(ch2.data(), &pose);
  ExpectNear(pose.end[1], {0, 0, -2});
}

TEST(FkTest, RootTranslatesAndRotatesEverything) {
  absl::StatusOr<Skeleton> s = ParseAsf(Asf("1 0 0", "0 0 0"), "t.asf");
  ASSERT_TRUE(s.ok());
  Kinematics fk(*s);
  Pose pose;
  std::vector<double> ch(s->NumChannels(), 0.0);
  ch[0] = 10, ch[1] = 20, ch[2] = 30;
  ch[4] = 90;  // root ry: (1,0,0) → (0,0,-1); (0,0,1) → (1,0,0)
  fk.Compute(ch.data(), &pose);
  ExpectNear(pose.start[0], {10, 20, 30});
  ExpectNear(pose.end[1], {10, 18, 30});
  ExpectNear(pose.end[2], {10, 18, 27});
  ExpectNear(pose.end[3], {11, 18, 27});
}

TEST(FkTest, RealClipKeepsBoneLengthsAndChainsBones) {
  absl::StatusOr<Skeleton> s = ReadAsfFile("data/cmu/35.asf");
  ASSERT_TRUE(s.ok());
  absl::StatusOr<Motion> m = ReadAmcFile("data/cmu/35_01.amc", *s);
  ASSERT_TRUE(m.ok());
  Kinematics fk(*s);
  Pose pose;
  double min_foot = 1e9, max_foot = -1e9;
  const int lfoot = s->FindBone("lfoot");
  for (int f = 0; f < m->num_frames(); f += 7) {
    fk.Compute(m->frames.row(f).data(), &pose);
    for (size_t b = 1; b < s->bones.size(); ++b) {
      EXPECT_NEAR((pose.end[b] - pose.start[b]).norm(), s->bones[b].length, 1e-9);
      ExpectNear(pose.start[b], pose.end[s->bones[b].parent]);
      EXPECT_NEAR((pose.world[b].transpose() * pose.world[b] - Eigen::Matrix3d::Identity()).norm(),
                  0, 1e-9);
    }
    min_foot = std::min(min_foot, pose.end[lfoot].y());
    max_foot = std::max(max_foot, pose.end[lfoot].y());
  }
  // Walking: the ankle swings up and down by a few units (1 unit = 5.6 cm), far below the root.
  EXPECT_GT(max_foot - min_foot, 1.0);
  EXPECT_LT(max_foot, m->frames(0, 1) - 10.0);
}

TEST(RotationTest, EulerAnglesRecomposeAndStayContinuous) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-180, 180);
  const std::array<std::array<int, 3>, 3> orders = {{{0, 1, 2}, {1, 0, 2}, {2, 0, 1}}};
  for (const auto& axes : orders) {
    for (int i = 0; i < 200; ++i) {
      std::array<double, 3> a = {u(rng), u(rng) * 0.45, u(rng)};
      const Eigen::Matrix3d r = EulerRotation(axes, a);
      std::array<double, 3> e = EulerAngles(r, axes, std::nullopt);
      EXPECT_NEAR((EulerRotation(axes, e) - r).norm(), 0, 1e-9);
      // Near a given previous value, the decomposition returns that branch, unwrapped.
      std::array<double, 3> prev = {a[0] + 720.5, a[1] - 0.3, a[2] - 359.8};
      e = EulerAngles(r, axes, prev);
      EXPECT_NEAR(e[0], a[0] + 720, 1e-6);
      EXPECT_NEAR(e[1], a[1], 1e-6);
      EXPECT_NEAR(e[2], a[2] - 360, 1e-6);
    }
  }
  EXPECT_DOUBLE_EQ(UnwrapNear(-179, 179), 181);
  EXPECT_DOUBLE_EQ(WrapDegrees(540), 180);
}

}  // namespace
}  // namespace tdbn::mocap
