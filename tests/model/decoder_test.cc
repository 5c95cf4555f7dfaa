// FitLinearDecoder: recovers an exact affine map, is the least-squares optimum on noisy data
// (residuals orthogonal to every code unit and the constant), and rejects bad input.
#include "core/model/decoder.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/model/random.h"

namespace tdbn::model {
namespace {

MatrixF RandomCodes(int hidden, int frames, Rng* rng) {
  MatrixF codes(hidden, frames);
  for (int j = 0; j < frames; ++j) {
    for (int i = 0; i < hidden; ++i) codes(i, j) = rng->Uniform();
  }
  return codes;
}

TEST(DecoderTest, RecoversAnExactAffineMap) {
  Rng rng(7);
  const MatrixF codes = RandomCodes(6, 400, &rng);
  MatrixF w(4, 6);
  VectorF b(4);
  for (int i = 0; i < 4; ++i) {
    b(i) = rng.Normal();
    for (int j = 0; j < 6; ++j) w(i, j) = rng.Normal();
  }
  const MatrixF visible = (w * codes).colwise() + b;
  absl::StatusOr<LinearDecoder> d = FitLinearDecoder(codes, visible, /*ridge=*/0);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_FALSE(d->tied());
  EXPECT_LT((d->w - w).cwiseAbs().maxCoeff(), 1e-3f);
  EXPECT_LT((d->b - b).cwiseAbs().maxCoeff(), 1e-3f);
}

TEST(DecoderTest, ResidualsAreOrthogonalToTheCodesOnNoisyData) {
  Rng rng(11);
  const MatrixF codes = RandomCodes(5, 300, &rng);
  MatrixF visible(3, 300);
  for (int j = 0; j < 300; ++j) {
    for (int i = 0; i < 3; ++i) visible(i, j) = std::sin(3.0f * codes(i, j)) + 0.3f * rng.Normal();
  }
  absl::StatusOr<LinearDecoder> d = FitLinearDecoder(codes, visible, /*ridge=*/0);
  ASSERT_TRUE(d.ok()) << d.status();
  const MatrixF residual = visible - ((d->w * codes).colwise() + d->b);
  // The normal equations: Σ_t r_t code_tᵀ = 0 and Σ_t r_t = 0.
  EXPECT_LT((residual * codes.transpose()).cwiseAbs().maxCoeff() / 300, 1e-4f);
  EXPECT_LT(residual.rowwise().sum().cwiseAbs().maxCoeff() / 300, 1e-4f);
  // Any other affine map does worse.
  const double best = residual.squaredNorm();
  MatrixF w = d->w;
  w(1, 2) += 0.05f;
  EXPECT_GT((visible - ((w * codes).colwise() + d->b)).squaredNorm(), best);
}

TEST(DecoderTest, RidgeKeepsDuplicateUnitsSolvable) {
  Rng rng(3);
  MatrixF codes = RandomCodes(4, 200, &rng);
  codes.row(3) = codes.row(2);  // a duplicate unit: the plain normal equations are singular
  const MatrixF visible = codes.topRows(2);
  absl::StatusOr<LinearDecoder> d = FitLinearDecoder(codes, visible);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_TRUE(d->w.allFinite());
  const MatrixF residual = visible - ((d->w * codes).colwise() + d->b);
  EXPECT_LT(residual.cwiseAbs().maxCoeff(), 0.05f);
}

TEST(DecoderTest, RejectsBadInput) {
  Rng rng(1);
  const MatrixF codes = RandomCodes(3, 50, &rng);
  EXPECT_EQ(FitLinearDecoder(codes, MatrixF(2, 49)).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FitLinearDecoder(MatrixF(0, 50), MatrixF::Zero(2, 50)).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FitLinearDecoder(codes, MatrixF(0, 50)).status().code(),
            absl::StatusCode::kInvalidArgument);
  MatrixF bad = MatrixF::Zero(2, 50);
  bad(1, 7) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(FitLinearDecoder(codes, bad).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FitLinearDecoder(codes, MatrixF::Zero(2, 50), -1).status().code(),
            absl::StatusCode::kInvalidArgument);
  // Without a ridge, a constant unit duplicates the bias: singular, reported, not a crash.
  MatrixF constant = codes;
  constant.row(0).setOnes();
  absl::StatusOr<LinearDecoder> d = FitLinearDecoder(constant, MatrixF::Zero(2, 50), 0);
  if (!d.ok()) {
    EXPECT_EQ(d.status().code(), absl::StatusCode::kFailedPrecondition);
  } else {
    EXPECT_TRUE(d->w.allFinite());
  }
}

}  // namespace
}  // namespace tdbn::model
