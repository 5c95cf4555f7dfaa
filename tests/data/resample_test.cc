#include "core/data/resample.h"

#include <cmath>

#include "core/mocap/amc.h"
#include "core/mocap/asf.h"
#include "gtest/gtest.h"

namespace tdbn::data {
namespace {

// A one-bone skeleton whose only channel is a rotation (rx).
mocap::Skeleton OneChannel() {
  mocap::Skeleton s;
  mocap::Bone root;
  root.name = "root";
  root.direction.setZero();
  root.axis_deg.setZero();
  root.dofs = {mocap::Dof::kRx};
  s.bones.push_back(root);
  return s;
}

mocap::Motion Sine(double hz, int frames) {
  mocap::Motion m;
  m.fps = 120;
  m.frames.resize(frames, 1);
  for (int f = 0; f < frames; ++f) m.frames(f, 0) = 10.0 * std::sin(2 * M_PI * hz * f / 120.0);
  return m;
}

double Amplitude(const mocap::Motion& m, int skip) {
  return m.frames.col(0).segment(skip, m.num_frames() - 2 * skip).cwiseAbs().maxCoeff();
}

TEST(ResampleTest, KernelIsSymmetricWithUnitGain) {
  const std::vector<double> k = LowPassKernel(3);
  ASSERT_EQ(k.size(), 13u);
  double sum = 0;
  for (size_t i = 0; i < k.size(); ++i) {
    sum += k[i];
    EXPECT_DOUBLE_EQ(k[i], k[k.size() - 1 - i]);
  }
  EXPECT_NEAR(sum, 1.0, 1e-12);
  EXPECT_EQ(LowPassKernel(1), std::vector<double>{1.0});
}

TEST(ResampleTest, PassesGaitFrequenciesAndRemovesAliases) {
  const mocap::Skeleton s = OneChannel();
  // 2 Hz (a stride) passes; 35 Hz would alias to 5 Hz at 40 fps without the filter.
  absl::StatusOr<mocap::Motion> slow = Resample(s, Sine(2.0, 1200), 40.0);
  absl::StatusOr<mocap::Motion> fast = Resample(s, Sine(35.0, 1200), 40.0);
  ASSERT_TRUE(slow.ok() && fast.ok());
  EXPECT_NEAR(Amplitude(*slow, 10), 10.0, 0.2);
  EXPECT_LT(Amplitude(*fast, 10), 1.0);
  // Plain decimation would keep most of that alias.
  mocap::Motion raw = Sine(35.0, 1200);
  double decimated = 0;
  for (int f = 30; f < 1170; f += 3) decimated = std::max(decimated, std::abs(raw.frames(f, 0)));
  EXPECT_GT(decimated, 5.0);
}

TEST(ResampleTest, FrameCountsAndRates) {
  absl::StatusOr<mocap::Skeleton> s = mocap::ReadAsfFile("data/cmu/35.asf");
  ASSERT_TRUE(s.ok());
  absl::StatusOr<mocap::Motion> m = mocap::ReadAmcFile("data/cmu/35_01.amc", *s);
  ASSERT_TRUE(m.ok());
  for (double fps : {120.0, 60.0, 40.0, 30.0}) {
    absl::StatusOr<mocap::Motion> r = Resample(*s, *m, fps);
    ASSERT_TRUE(r.ok()) << r.status();
    const int k = static_cast<int>(120 / fps);
    EXPECT_EQ(r->num_frames(), (358 + k - 1) / k);
    EXPECT_DOUBLE_EQ(r->fps, fps);
  }
  absl::StatusOr<mocap::Motion> same = Resample(*s, *m, 120.0);
  EXPECT_EQ(same->frames, m->frames);  // 35_01 never wraps, so factor 1 is the identity
  EXPECT_FALSE(Resample(*s, *m, 50.0).ok());
  EXPECT_FALSE(Resample(*s, *m, 240.0).ok());
  EXPECT_FALSE(Resample(*s, *m, 0.0).ok());
  EXPECT_FALSE(Resample(*s, *m, NAN).ok());
}

TEST(ResampleTest, UnwrapsRootYawAcrossPlusMinus180) {
  const mocap::Skeleton s = OneChannel();
  mocap::Motion m;
  m.fps = 120;
  m.frames.resize(6, 1);
  m.frames << 170, 178, -176, -170, 179, 175;  // 170..184..190 then back across the wrap
  UnwrapRotations(s, &m);
  EXPECT_DOUBLE_EQ(m.frames(2, 0), 184);
  EXPECT_DOUBLE_EQ(m.frames(3, 0), 190);
  EXPECT_DOUBLE_EQ(m.frames(4, 0), 179);
  // Filtering the wrapped signal would average 178 and -176 to ~0; unwrapped it stays near 180.
  mocap::Motion wrapped;
  wrapped.fps = 120;
  wrapped.frames.resize(60, 1);
  for (int f = 0; f < 60; ++f) wrapped.frames(f, 0) = f % 2 ? 179.0 : -179.0;
  absl::StatusOr<mocap::Motion> r = Resample(s, wrapped, 40.0);
  ASSERT_TRUE(r.ok());
  for (int f = 0; f < r->num_frames(); ++f) EXPECT_GT(std::abs(r->frames(f, 0)), 170.0);
}

TEST(ResampleTest, SliceChecksRange) {
  mocap::Motion m = Sine(1, 100);
  EXPECT_EQ(SliceFrames(m, 10, 20)->num_frames(), 10);
  EXPECT_EQ(SliceFrames(m, 10, -1)->num_frames(), 90);
  EXPECT_FALSE(SliceFrames(m, 10, 101).ok());
  EXPECT_FALSE(SliceFrames(m, 20, 20).ok());
  EXPECT_FALSE(SliceFrames(m, -1, 20).ok());
}

}  // namespace
}  // namespace tdbn::data
