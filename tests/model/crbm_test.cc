// Binary CRBM: conditionals and free energy against brute-force enumeration, the CD gradient
// against the exact conditional log-likelihood gradient, the clamped control phase, and learning
// and regenerating periodic sequences that switch with the control pattern.
#include "core/model/crbm.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/model/math.h"

namespace tdbn::model {
namespace {

CrbmParams TinyCrbm(int num_control, int num_free) {
  const int nv = 3, order = 2, nh = num_control + num_free;
  Rng rng(42);
  auto random = [&](int r, int c, float s) {
    MatrixF m(r, c);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = s * rng.Normal();
    return m;
  };
  CrbmParams crbm;
  crbm.order = order;
  crbm.num_control = num_control;
  crbm.num_free_hidden = num_free;
  crbm.w = random(nv, nh, 0.8f);
  crbm.a = random(nv, order * nv, 0.5f);
  crbm.bp = random(nh, order * nv, 0.5f);
  crbm.b = random(nv, 1, 0.3f);
  crbm.c = random(nh, 1, 0.3f);
  return crbm;
}

Eigen::VectorXd Bits(int bits, int n) {
  Eigen::VectorXd x(n);
  for (int j = 0; j < n; ++j) x(j) = (bits >> j) & 1;
  return x;
}

// E(v, h | past) = −vᵀWh − b̂ᵀv − ĉᵀh.
double Energy(const CrbmParams& c, const Eigen::VectorXd& v, const Eigen::VectorXd& h,
              const Eigen::VectorXd& past) {
  const Eigen::VectorXd vb = c.a.cast<double>() * past + c.b.cast<double>();
  const Eigen::VectorXd hb = c.bp.cast<double>() * past + c.c.cast<double>();
  return -v.dot(c.w.cast<double>() * h) - vb.dot(v) - hb.dot(h);
}

TEST(CrbmTest, ConditionalsAndFreeEnergyMatchEnumeration) {
  const CrbmParams crbm = TinyCrbm(0, 2);
  MatrixF past(6, 1);
  past << 1, 0, 1, 0, 1, 1;
  const Eigen::VectorXd p = past.col(0).cast<double>();
  MatrixF vb, hb;
  CrbmDynamicBiases(crbm, past, &vb, &hb);
  for (int vs = 0; vs < 8; ++vs) {
    const Eigen::VectorXd v = Bits(vs, 3);
    double z = 0;
    std::vector<double> w(4);
    for (int hs = 0; hs < 4; ++hs) z += w[hs] = std::exp(-Energy(crbm, v, Bits(hs, 2), p));
    MatrixF probs;
    CrbmHiddenProbabilities(crbm, v.cast<float>(), hb, &probs);
    for (int j = 0; j < 2; ++j) {
      double marginal = 0;
      for (int hs = 0; hs < 4; ++hs) marginal += ((hs >> j) & 1) * w[hs] / z;
      EXPECT_NEAR(probs(j, 0), marginal, 1e-5);
    }
    EXPECT_NEAR(CrbmFreeEnergy(crbm, v.cast<float>(), past.col(0)), -std::log(z), 1e-5);
  }
  for (int hs = 0; hs < 4; ++hs) {
    const Eigen::VectorXd h = Bits(hs, 2);
    double z = 0;
    std::vector<double> w(8);
    for (int vs = 0; vs < 8; ++vs) z += w[vs] = std::exp(-Energy(crbm, Bits(vs, 3), h, p));
    MatrixF probs;
    CrbmVisibleProbabilities(crbm, h.cast<float>(), vb, &probs);
    for (int i = 0; i < 3; ++i) {
      double marginal = 0;
      for (int vs = 0; vs < 8; ++vs) marginal += ((vs >> i) & 1) * w[vs] / z;
      EXPECT_NEAR(probs(i, 0), marginal, 1e-5);
    }
  }
}

// Exact gradient of mean log p(v | past) w.r.t. W: <v hᵀ>_data − <v hᵀ>_model, by enumeration.
MatrixF ExactWGradient(const CrbmParams& crbm, const MatrixF& v, const MatrixF& past) {
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(3, crbm.w.cols());
  const int nh = static_cast<int>(crbm.w.cols());
  for (int n = 0; n < v.cols(); ++n) {
    const Eigen::VectorXd p = past.col(n).cast<double>();
    std::vector<double> w(8 << nh);
    double z = 0;
    for (int s = 0; s < (8 << nh); ++s)
      z += w[s] = std::exp(-Energy(crbm, Bits(s & 7, 3), Bits(s >> 3, nh), p));
    for (int s = 0; s < (8 << nh); ++s)
      g -= w[s] / z * Bits(s & 7, 3) * Bits(s >> 3, nh).transpose();
    MatrixF hb_all, vb_all, h;
    CrbmDynamicBiases(crbm, past.col(n), &vb_all, &hb_all);
    CrbmHiddenProbabilities(crbm, v.col(n), hb_all, &h);
    g += v.col(n).cast<double>() * h.col(0).cast<double>().transpose();
  }
  return (g / v.cols()).cast<float>();
}

TEST(CrbmTest, CdGradientPointsAlongTheExactGradient) {
  CrbmParams crbm = TinyCrbm(0, 2);
  crbm.w *= 0.2f;
  Rng data_rng(9);
  MatrixF v(3, 200), past(6, 200);
  for (int n = 0; n < 200; ++n) {
    for (int i = 0; i < 6; ++i) past(i, n) = data_rng.Uniform() < 0.5f ? 1.0f : 0.0f;
    // The next frame copies the last one: a structure the gradient must move towards.
    for (int i = 0; i < 3; ++i) v(i, n) = past(i, n);
  }
  Rng rng(3);
  CrbmGradient g;
  MatrixF sum = MatrixF::Zero(3, 2);
  for (int r = 0; r < 50; ++r) {
    CrbmCdGradient(crbm, v, past, MatrixF(0, 200), 1, &rng, &g);
    sum += g.w;
  }
  const MatrixF exact = ExactWGradient(crbm, v, past);
  EXPECT_GT(sum.cwiseProduct(exact).sum() / (sum.norm() * exact.norm()), 0.9f);
}

TEST(CrbmTest, ControlUnitsAreClampedInThePositivePhaseOnly) {
  // With control units only the reconstruction is deterministic: v1 = σ(W u + b̂),
  // h1 = σ(Wᵀ v1 + ĉ), and the gradient is (v0 uᵀ − v1 h1ᵀ) for the clamped pattern u.
  const CrbmParams crbm = TinyCrbm(2, 0);
  MatrixF v0(3, 1), past(6, 1), control(2, 1);
  v0 << 1, 0, 1;
  past << 0, 1, 1, 1, 0, 0;
  control << 1, 0;
  Rng rng(1);
  CrbmGradient g;
  CrbmCdGradient(crbm, v0, past, control, 1, &rng, &g);
  MatrixF vb, hb, v1, h1;
  CrbmDynamicBiases(crbm, past, &vb, &hb);
  CrbmVisibleProbabilities(crbm, control, vb, &v1);
  CrbmHiddenProbabilities(crbm, v1, hb, &h1);
  const MatrixF expected_w = v0 * control.transpose() - v1 * h1.transpose();
  EXPECT_LT((g.w - expected_w).norm(), 1e-6f);
  EXPECT_LT((g.c - (control - h1).col(0)).norm(), 1e-6f);
  EXPECT_LT((g.a - (v0 - v1) * past.transpose()).norm(), 1e-6f);
}

// Two periodic one-hot sequences over 6 units: control 0 cycles forwards, control 1 backwards.
MatrixF Cycle(int frames, int step) {
  MatrixF codes = MatrixF::Constant(6, frames, 0.05f);
  for (int t = 0; t < frames; ++t) codes(((t * step) % 6 + 6) % 6, t) = 0.95f;
  return codes;
}

// Free-running mean-field generation for 30 frames from two seed frames of `forward` that step in
// the direction `step`: how many frames the argmax moves one unit that way.
int StepsAlongTheCycle(const CrbmParams& crbm, const MatrixF& forward, float control, int step) {
  MatrixF codes = MatrixF::Zero(6, 32);
  codes.col(0) = forward.col(6);
  codes.col(1) = step > 0 ? forward.col(7) : forward.col(5);
  int correct = 0;
  for (int t = 2; t < 32; ++t) {
    MatrixF past(12, 1), vb, hb, v;
    StackPast(codes, t, 2, past.data());
    CrbmDynamicBiases(crbm, past, &vb, &hb);
    CrbmVisibleProbabilities(crbm, MatrixF::Constant(4, 1, control), vb, &v);
    codes.col(t) = v;
    Eigen::Index prev, next;
    codes.col(t - 1).maxCoeff(&prev);
    codes.col(t).maxCoeff(&next);
    correct += (next == ((prev + step) % 6 + 6) % 6);
  }
  return correct;
}

// The forward cycle under control 0 and the backward one under control 1, and a schedule that
// learns them.
class CrbmCycleTest : public ::testing::Test {
 protected:
  CrbmCycleTest() {
    options.epochs = 300;
    options.batch_size = 20;
    options.learning_rate = 0.05f;
  }
  const MatrixF forward = Cycle(120, 1), backward = Cycle(120, -1);
  const std::vector<CrbmSequence> sequences = {{&forward, VectorF::Zero(4)},
                                               {&backward, VectorF::Ones(4)}};
  CdOptions options;
};

TEST_F(CrbmCycleTest, LearnsAndRegeneratesPeriodicSequencesPerControl) {
  std::vector<float> errors;
  absl::StatusOr<CrbmParams> crbm =
      TrainCrbm(sequences, {2, 4, 0}, options,
                [&](const EpochReport& r) { errors.push_back(r.reconstruction_error); });
  ASSERT_TRUE(crbm.ok()) << crbm.status();
  EXPECT_LT(errors.back(), 0.25f * errors.front());
  // Under each control the argmax walks the cycle in the control's direction.
  for (const auto& [control, step] : {std::pair{0.0f, 1}, std::pair{1.0f, -1}}) {
    EXPECT_EQ(StepsAlongTheCycle(*crbm, forward, control, step), 30) << "control " << control;
  }
}

// What past noise buys (a walk that keeps its loop from disturbed starts) shows on the real
// model: tests/experiments/behaviour_test.cc (the experiments' check 1). Here: it stays a
// training option that learns, is reproducible, and only acts when set.
TEST_F(CrbmCycleTest, PastNoiseStillLearnsTheCyclesAndIsReproducible) {
  absl::StatusOr<CrbmParams> clean = TrainCrbm(sequences, {2, 4, 0}, options);
  options.past_noise = 0.2f;
  absl::StatusOr<CrbmParams> noisy = TrainCrbm(sequences, {2, 4, 0}, options);
  absl::StatusOr<CrbmParams> again = TrainCrbm(sequences, {2, 4, 0}, options);
  ASSERT_TRUE(clean.ok() && noisy.ok() && again.ok());
  EXPECT_EQ(noisy->a, again->a);
  EXPECT_EQ(noisy->w, again->w);
  EXPECT_GT((noisy->a - clean->a).norm(), 1e-3f);
  for (const auto& [control, step] : {std::pair{0.0f, 1}, std::pair{1.0f, -1}}) {
    EXPECT_EQ(StepsAlongTheCycle(*noisy, forward, control, step), 30) << "control " << control;
  }
  options.past_noise = 1.5f;
  EXPECT_EQ(TrainCrbm(sequences, {2, 4, 0}, options).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(CrbmTest, WindowsNeverCrossSequences) {
  // A sequence no longer than the order contributes no window: training on it alone fails.
  const MatrixF short_codes = MatrixF::Constant(3, 2, 0.5f);
  std::vector<CrbmSequence> sequences = {{&short_codes, VectorF()}};
  EXPECT_EQ(TrainCrbm(sequences, {2, 0, 1}, CdOptions{}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(CrbmTest, RejectsBadInput) {
  const MatrixF codes = MatrixF::Constant(3, 10, 0.5f);
  MatrixF nan_codes = codes;
  nan_codes(0, 3) = std::nanf("");
  CdOptions options;
  options.epochs = 1;
  std::vector<CrbmSequence> wrong_control = {{&codes, VectorF::Zero(3)}};
  EXPECT_EQ(TrainCrbm(wrong_control, {2, 2, 0}, options).status().code(),
            absl::StatusCode::kInvalidArgument);
  std::vector<CrbmSequence> nan = {{&nan_codes, VectorF()}};
  EXPECT_EQ(TrainCrbm(nan, {2, 0, 1}, options).status().code(), absl::StatusCode::kInvalidArgument);
  std::vector<CrbmSequence> ok = {{&codes, VectorF()}};
  EXPECT_EQ(TrainCrbm(ok, {0, 0, 1}, options).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(TrainCrbm({}, {2, 0, 1}, options).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(TrainCrbm(ok, {2, 0, 1}, options).ok());
}

}  // namespace
}  // namespace tdbn::model
