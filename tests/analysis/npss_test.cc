#include "core/analysis/npss.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace tdbn::analysis {
namespace {

// Channels are sines at `hz` (each channel its own amplitude), sampled at 40 fps.
Eigen::MatrixXd Tones(int frames, double hz, double phase = 0) {
  Eigen::MatrixXd m(frames, 3);
  for (int t = 0; t < frames; ++t) {
    for (int c = 0; c < 3; ++c) {
      m(t, c) = (c + 1) * std::sin(2 * std::numbers::pi * hz * t / 40.0 + phase + c);
    }
  }
  return m;
}

TEST(NpssTest, IdenticalIsZero) {
  auto v = Npss(Tones(400, 0.9), Tones(400, 0.9), {});
  ASSERT_TRUE(v.ok()) << v.status();
  EXPECT_NEAR(*v, 0, 1e-12);
}

TEST(NpssTest, PhaseDoesNotMatterAndLengthMayDiffer) {
  auto v = Npss(Tones(400, 0.9), Tones(300, 0.9, 1.3), {});
  ASSERT_TRUE(v.ok()) << v.status();
  EXPECT_LT(*v, 0.05);
}

TEST(NpssTest, PureTonesAreTheirFrequencyDifferenceApart) {
  // EMD between two narrow spectral peaks is the distance between them (Hz).
  double previous = 0;
  for (double shift : {0.3, 0.6, 1.2, 2.4}) {
    auto v = Npss(Tones(512, 0.9), Tones(512, 0.9 + shift), {});
    ASSERT_TRUE(v.ok()) << v.status();
    EXPECT_NEAR(*v, shift, 0.1 * shift + 0.02) << shift;
    EXPECT_GT(*v, previous);
    previous = *v;
  }
}

TEST(NpssTest, SpectrumPeakAtToneFrequency) {
  SpectrumOptions options;
  auto p = PowerSpectra(Tones(512, 2.5), options);
  ASSERT_TRUE(p.ok());
  Eigen::Index peak = 0;
  p->col(0).maxCoeff(&peak);
  EXPECT_NEAR(peak * options.fps / options.window, 2.5, 40.0 / 128);
}

TEST(NpssTest, RejectsBadInput) {
  EXPECT_FALSE(Npss(Tones(400, 1), Tones(400, 1).leftCols(2), {}).ok());
  EXPECT_FALSE(Npss(Tones(100, 1), Tones(400, 1), {}).ok());  // shorter than a window
  Eigen::MatrixXd bad = Tones(400, 1);
  bad(5, 0) = std::nan("");
  EXPECT_FALSE(Npss(Tones(400, 1), bad, {}).ok());
  EXPECT_FALSE(Npss(Eigen::MatrixXd::Zero(400, 3), Tones(400, 1), {}).ok());
}

}  // namespace
}  // namespace tdbn::analysis
