#include "core/data/features.h"

#include <cstdio>

#include "core/data/resample.h"
#include "core/mocap/amc.h"
#include "core/mocap/asf.h"
#include "core/mocap/fk.h"
#include "core/mocap/rotation.h"
#include "gtest/gtest.h"

namespace tdbn::data {
namespace {

struct Loaded {
  mocap::Skeleton skeleton;
  mocap::Motion motion;  // at 40 fps
};

Loaded Load(const std::string& asf, const std::string& amc, int first = 0, int end = -1) {
  Loaded l;
  absl::StatusOr<mocap::Skeleton> s = mocap::ReadAsfFile("data/cmu/" + asf);
  EXPECT_TRUE(s.ok());
  l.skeleton = *s;
  absl::StatusOr<mocap::Motion> m = mocap::ReadAmcFile("data/cmu/" + amc, l.skeleton);
  EXPECT_TRUE(m.ok());
  absl::StatusOr<mocap::Motion> sliced = SliceFrames(*m, first, end);
  EXPECT_TRUE(sliced.ok());
  absl::StatusOr<mocap::Motion> r = Resample(l.skeleton, *sliced, 40.0);
  EXPECT_TRUE(r.ok());
  l.motion = *r;
  return l;
}

// Features → channels from the state at frame 0 reproduces the root trajectory and every joint's
// world position of frames 1.. (float features: tolerance well under a millimetre-scale unit).
void ExpectInverse(const Loaded& l, bool root_motion) {
  absl::StatusOr<ChannelLayout> layout = MakeLayout(l.skeleton, root_motion);
  ASSERT_TRUE(layout.ok());
  absl::StatusOr<FeatureMatrix> features = MotionToFeatures(l.skeleton, *layout, l.motion);
  ASSERT_TRUE(features.ok()) << features.status();
  ASSERT_EQ(features->cols(), layout->num_features());
  // A layout read back from a model file has no channel_index cache: same result.
  ChannelLayout uncached = *layout;
  uncached.channel_index.clear();
  absl::StatusOr<FeatureMatrix> again = MotionToFeatures(l.skeleton, uncached, l.motion);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *features);
  mocap::Kinematics fk(l.skeleton);
  mocap::Pose want, got;
  RootState state = RootStateAt(l.skeleton, l.motion.frames.row(0).data());
  std::vector<double> channels(l.skeleton.NumChannels());
  double worst_joint = 0, worst_root = 0;
  for (int f = 1; f < l.motion.num_frames(); ++f) {
    if (!root_motion) {  // the paper's layout carries no trajectory: place the root as captured
      state.position = l.motion.frames.row(f).head<3>().transpose();
    }
    FeaturesToChannels(l.skeleton, f % 2 ? *layout : uncached, features->row(f).data(), &state,
                       channels.data());
    fk.Compute(l.motion.frames.row(f).data(), &want);
    fk.Compute(channels.data(), &got);
    worst_root = std::max(worst_root, (want.start[0] - got.start[0]).norm());
    for (size_t b = 0; b < want.end.size(); ++b) {
      worst_joint = std::max(worst_joint, (want.end[b] - got.end[b]).norm());
    }
  }
  std::printf(
      "features->channels: max root error %.2e, max joint error %.2e units over %d frames\n",
      worst_root, worst_joint, l.motion.num_frames() - 1);
  EXPECT_LT(worst_root, 1e-3);
  EXPECT_LT(worst_joint, 2e-3);
}

TEST(FeaturesTest, RootMotionInverseOnAWalk) { ExpectInverse(Load("35.asf", "35_01.amc"), true); }
TEST(FeaturesTest, RootMotionInverseOnARun) { ExpectInverse(Load("35.asf", "35_17.amc"), true); }
TEST(FeaturesTest, RootMotionInverseOnTwistsAndBends) {
  // 13_29: jumping jacks, side twists and toe touches: large heading and pitch changes.
  ExpectInverse(Load("13.asf", "13_29.amc", 0, 3000), true);
}
TEST(FeaturesTest, PaperLayoutInverse) { ExpectInverse(Load("35.asf", "35_01.amc"), false); }

TEST(FeaturesTest, WalkGoesForwardInTheHeadingFrame) {
  const Loaded l = Load("35.asf", "35_01.amc");
  absl::StatusOr<ChannelLayout> layout = MakeLayout(l.skeleton, true);
  ASSERT_TRUE(layout.ok());
  absl::StatusOr<FeatureMatrix> f = MotionToFeatures(l.skeleton, *layout, l.motion);
  ASSERT_TRUE(f.ok());
  const float forward = f->col(59).mean(), lateral = f->col(60).mean();
  // README: subject 35 walks at 1.1-1.3 m/s; 1 unit = 0.0564 m; per frame at 40 fps.
  const double speed_mps = forward * 0.0564 * 40.0;
  std::printf("35_01: forward %.3f, lateral %.3f units/frame (%.2f m/s)\n", forward, lateral,
              speed_mps);
  EXPECT_GT(speed_mps, 1.0);
  EXPECT_LT(speed_mps, 1.4);
  EXPECT_LT(std::abs(lateral), 0.2 * forward);
  // Relative root yaw stays small while the absolute heading carries the direction.
  EXPECT_LT(f->col(1).cwiseAbs().maxCoeff(), 30.0f);
  EXPECT_GT(f->col(62).minCoeff(), 10.0f);  // root height (units) above the ground
}

TEST(FeaturesTest, PureYawIsAllHeading) {
  mocap::Skeleton s;
  mocap::Bone root;
  root.name = "root";
  root.direction.setZero();
  root.axis_deg.setZero();
  root.dofs = {mocap::Dof::kTx, mocap::Dof::kTy, mocap::Dof::kTz,
               mocap::Dof::kRx, mocap::Dof::kRy, mocap::Dof::kRz};
  s.bones.push_back(root);
  ChannelLayout layout;  // trunk-only layout built by hand: MakeLayout needs all five parts
  layout.root_motion = true;
  layout.joint_channels = {{0, mocap::Dof::kRx}, {0, mocap::Dof::kRy}, {0, mocap::Dof::kRz}};
  layout.channel_index = {3, 4, 5};
  mocap::Motion m;
  m.fps = 40;
  m.frames.setZero(100, 6);
  for (int f = 0; f < 100; ++f) {
    m.frames(f, 4) = mocap::WrapDegrees(2.0 * f);  // turning 2 degrees per frame, wrapping
    m.frames(f, 0) = f;                            // moving along +x
    m.frames(f, 1) = 17;
  }
  absl::StatusOr<FeatureMatrix> feat = MotionToFeatures(s, layout, m);
  ASSERT_TRUE(feat.ok());
  for (int f = 0; f < 100; ++f) {
    EXPECT_NEAR((*feat)(f, 5), 2.0, 1e-4) << f;  // heading rate
    EXPECT_NEAR((*feat)(f, 1), 0.0, 1e-4) << f;  // relative yaw
    EXPECT_NEAR((*feat)(f, 6), 17.0, 1e-4);
    EXPECT_NEAR(std::hypot((*feat)(f, 3), (*feat)(f, 4)), 1.0, 1e-4);
  }
  // At frame 1 the body (heading 0 at frame 0, facing +z) stepped along +x: a lateral step.
  EXPECT_NEAR((*feat)(1, 4), 1.0, 1e-4);
}

}  // namespace
}  // namespace tdbn::data
