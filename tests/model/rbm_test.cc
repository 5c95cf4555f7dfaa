// Gaussian-Bernoulli RBM: conditionals and free energy against brute-force enumeration of the
// hidden states, the CD gradient against the exact log-likelihood gradient, and training.
#include "core/model/rbm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace tdbn::model {
namespace {

RbmParams TinyRbm() {
  RbmParams rbm;
  rbm.w.resize(3, 2);
  rbm.w << 0.5f, -0.3f, 0.2f, 0.8f, -0.6f, 0.1f;
  rbm.b = VectorF(3);
  rbm.b << 0.1f, -0.2f, 0.3f;
  rbm.c = VectorF(2);
  rbm.c << -0.4f, 0.2f;
  return rbm;
}

// E(v, h) = ½|v|² − vᵀWh − bᵀv − cᵀh.
double Energy(const RbmParams& rbm, const Eigen::VectorXd& v, const Eigen::VectorXd& h) {
  return 0.5 * v.squaredNorm() - v.dot(rbm.w.cast<double>() * h) - rbm.b.cast<double>().dot(v) -
         rbm.c.cast<double>().dot(h);
}

Eigen::VectorXd HiddenState(int bits, int n) {
  Eigen::VectorXd h(n);
  for (int j = 0; j < n; ++j) h(j) = (bits >> j) & 1;
  return h;
}

TEST(RbmTest, ConditionalsMatchEnumeration) {
  const RbmParams rbm = TinyRbm();
  MatrixF v(3, 1);
  v << 0.7f, -1.2f, 0.4f;
  // p(h | v) ∝ exp(−E(v, h)) over the 4 hidden states; marginal p(h_j = 1 | v).
  std::vector<double> weight(4);
  double z = 0;
  for (int s = 0; s < 4; ++s)
    z += weight[s] = std::exp(-Energy(rbm, v.col(0).cast<double>(), HiddenState(s, 2)));
  MatrixF probs;
  RbmHiddenProbabilities(rbm, v, &probs);
  for (int j = 0; j < 2; ++j) {
    double p = 0;
    for (int s = 0; s < 4; ++s) p += ((s >> j) & 1) * weight[s] / z;
    EXPECT_NEAR(probs(j, 0), p, 1e-6) << "hidden " << j;
  }
  // E[v | h] is the minimiser of the (quadratic) energy in v: W h + b.
  MatrixF h(2, 1);
  h << 1, 0;
  MatrixF means;
  RbmVisibleMeans(rbm, h, &means);
  const Eigen::VectorXd mean = means.col(0).cast<double>();
  for (int i = 0; i < 3; ++i) {
    Eigen::VectorXd plus = mean, minus = mean;
    plus(i) += 1e-3;
    minus(i) -= 1e-3;
    const double e0 = Energy(rbm, mean, h.col(0).cast<double>());
    EXPECT_GT(Energy(rbm, plus, h.col(0).cast<double>()), e0);
    EXPECT_GT(Energy(rbm, minus, h.col(0).cast<double>()), e0);
  }
}

TEST(RbmTest, FreeEnergyMatchesEnumeration) {
  const RbmParams rbm = TinyRbm();
  for (const VectorF& v : {VectorF(VectorF::Zero(3)), VectorF(VectorF::Constant(3, 1.5f)),
                           VectorF(VectorF::LinSpaced(3, -2.0f, 1.0f))}) {
    double z = 0;
    for (int s = 0; s < 4; ++s) z += std::exp(-Energy(rbm, v.cast<double>(), HiddenState(s, 2)));
    // F(v) = −log Σ_h exp(−E) differs from ½|v−b|² − Σ softplus by the constant ½|b|².
    const double enumerated = -std::log(z) + 0.5 * rbm.b.cast<double>().squaredNorm();
    EXPECT_NEAR(RbmFreeEnergy(rbm, v), enumerated, 1e-5);
  }
}

// Exact gradient of the mean log-likelihood of `data` for a Gaussian RBM with few hidden units:
// integrating v out gives p(h) ∝ exp(cᵀh + ½|W h + b|²) and E[v | h] = W h + b.
RbmGradient ExactGradient(const RbmParams& rbm, const MatrixF& data) {
  const int nh = static_cast<int>(rbm.c.size());
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(rbm.w.rows(), nh);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(rbm.b.size()), c = Eigen::VectorXd::Zero(nh);
  MatrixF hp;
  RbmHiddenProbabilities(rbm, data, &hp);
  const Eigen::MatrixXd v = data.cast<double>(), h = hp.cast<double>();
  w += v * h.transpose() / data.cols();
  b += v.rowwise().mean();
  c += h.rowwise().mean();
  std::vector<double> logp(1 << nh);
  double max_logp = -1e300;
  for (int s = 0; s < (1 << nh); ++s) {
    const Eigen::VectorXd hs = HiddenState(s, nh);
    const Eigen::VectorXd mean = rbm.w.cast<double>() * hs + rbm.b.cast<double>();
    logp[s] = rbm.c.cast<double>().dot(hs) + 0.5 * mean.squaredNorm();
    max_logp = std::max(max_logp, logp[s]);
  }
  double z = 0;
  for (double& l : logp) z += l = std::exp(l - max_logp);
  for (int s = 0; s < (1 << nh); ++s) {
    const Eigen::VectorXd hs = HiddenState(s, nh);
    const Eigen::VectorXd mean = rbm.w.cast<double>() * hs + rbm.b.cast<double>();
    w -= logp[s] / z * mean * hs.transpose();
    b -= logp[s] / z * mean;
    c -= logp[s] / z * hs;
  }
  return {w.cast<float>(), b.cast<float>(), c.cast<float>(), 0};
}

// Mean log-likelihood, for finite differences (log Z by enumeration of h, v integrated).
double LogLikelihood(const RbmParams& rbm, const MatrixF& data) {
  const int nh = static_cast<int>(rbm.c.size());
  double z = 0;
  for (int s = 0; s < (1 << nh); ++s) {
    const Eigen::VectorXd hs = HiddenState(s, nh);
    const Eigen::VectorXd mean = rbm.w.cast<double>() * hs + rbm.b.cast<double>();
    z += std::exp(rbm.c.cast<double>().dot(hs) + 0.5 * mean.squaredNorm());
  }
  double sum = 0;
  for (int i = 0; i < data.cols(); ++i) {
    // log p(v) = −(F(v) + ½|b|²) − log Z − (n/2) log 2π; the constant does not matter.
    sum += -(RbmFreeEnergy(rbm, data.col(i)) + 0.5 * rbm.b.cast<double>().squaredNorm());
  }
  return sum / data.cols() - std::log(z);
}

MatrixF TwoClusterData(int n, uint64_t seed) {
  Rng rng(seed);
  MatrixF data(3, n);
  for (int i = 0; i < n; ++i) {
    const float sign = (i % 2) ? 1.5f : -1.5f;
    data.col(i) << sign + 0.3f * rng.Normal(), -sign + 0.3f * rng.Normal(), 0.3f * rng.Normal();
  }
  return data;
}

TEST(RbmTest, ExactGradientMatchesFiniteDifferences) {
  const RbmParams rbm = TinyRbm();
  const MatrixF data = TwoClusterData(20, 3);
  const RbmGradient exact = ExactGradient(rbm, data);
  for (int i = 0; i < rbm.w.size(); ++i) {
    RbmParams plus = rbm, minus = rbm;
    plus.w.data()[i] += 1e-3f;
    minus.w.data()[i] -= 1e-3f;
    const double numeric = (LogLikelihood(plus, data) - LogLikelihood(minus, data)) / 2e-3;
    EXPECT_NEAR(exact.w.data()[i], numeric, 2e-3) << "w[" << i << "]";
  }
}

TEST(RbmTest, CdGradientPointsAlongTheExactGradient) {
  RbmParams rbm = TinyRbm();
  rbm.w *= 0.1f;  // an early-training model, far from the data
  const MatrixF data = TwoClusterData(400, 5);
  Rng rng(7);
  RbmGradient cd, sum;
  sum.w = MatrixF::Zero(3, 2);
  for (int r = 0; r < 50; ++r) {
    RbmCdGradient(rbm, data, 1, &rng, &cd);
    sum.w += cd.w;
  }
  const RbmGradient exact = ExactGradient(rbm, data);
  const float cosine = sum.w.cwiseProduct(exact.w).sum() / (sum.w.norm() * exact.w.norm());
  EXPECT_GT(cosine, 0.9f);
}

TEST(RbmTest, TrainingLowersReconstructionError) {
  const MatrixF data = TwoClusterData(500, 11);
  CdOptions options;
  options.epochs = 40;
  options.batch_size = 50;
  std::vector<float> errors;
  absl::StatusOr<RbmParams> rbm = TrainRbm(
      data, 4, options, [&](const EpochReport& r) { errors.push_back(r.reconstruction_error); });
  ASSERT_TRUE(rbm.ok()) << rbm.status();
  ASSERT_EQ(errors.size(), 40u);
  EXPECT_LT(errors.back(), 0.5f * errors.front());
  // Encoding then decoding the cluster centres lands near them.
  MatrixF centre(3, 1), h, back;
  centre << 1.5f, -1.5f, 0;
  RbmHiddenProbabilities(*rbm, centre, &h);
  RbmVisibleMeans(*rbm, h, &back);
  EXPECT_LT((back - centre).norm(), 0.6f);
}

TEST(RbmTest, TrainingIsDeterministicPerSeed) {
  const MatrixF data = TwoClusterData(200, 2);
  CdOptions options;
  options.epochs = 5;
  absl::StatusOr<RbmParams> a = TrainRbm(data, 3, options);
  absl::StatusOr<RbmParams> b = TrainRbm(data, 3, options);
  options.seed = 2;
  absl::StatusOr<RbmParams> c = TrainRbm(data, 3, options);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->w, b->w);
  EXPECT_NE(a->w, c->w);
}

TEST(RbmTest, RejectsBadInput) {
  CdOptions options;
  EXPECT_EQ(TrainRbm(MatrixF(3, 0), 2, options).status().code(),
            absl::StatusCode::kInvalidArgument);
  MatrixF nan = MatrixF::Zero(3, 4);
  nan(1, 1) = std::nanf("");
  EXPECT_EQ(TrainRbm(nan, 2, options).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(TrainRbm(MatrixF::Zero(3, 4), 0, options).status().code(),
            absl::StatusCode::kInvalidArgument);
  options.learning_rate = -1;
  EXPECT_EQ(TrainRbm(MatrixF::Zero(3, 4), 2, options).status().code(),
            absl::StatusCode::kInvalidArgument);
  options.learning_rate = 1e-2f;
  options.batch_size = 0;
  EXPECT_EQ(TrainRbm(MatrixF::Zero(3, 4), 2, options).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace tdbn::model
