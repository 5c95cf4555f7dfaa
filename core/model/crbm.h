// Conditional RBM with binary visible units (the part RBMs' codes), `order` past-visible frames
// feeding the visible (A) and hidden (B) layers through directed edges, and a hidden layer whose
// first units are the control layer: clamped to the motion's pattern in the positive phase of
// training, free in the reconstruction. Samples are matrix columns.
#ifndef TDBN_CORE_MODEL_CRBM_H_
#define TDBN_CORE_MODEL_CRBM_H_

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "core/model/model.h"
#include "core/model/random.h"
#include "core/model/rbm.h"

namespace tdbn::model {

// Stacks frames t-1, ..., t-order of `codes` (visible x frames) into `past` (t >= order).
void StackPast(const MatrixF& codes, int t, int order, float* past);

// Visible and hidden biases given the past: b + A past, c + B past (columns of `past`).
void CrbmDynamicBiases(const CrbmParams& crbm, const MatrixF& past, MatrixF* visible_bias,
                       MatrixF* hidden_bias);
// p(h = 1 | v, past) = σ(Wᵀ v + ĉ).
void CrbmHiddenProbabilities(const CrbmParams& crbm, const MatrixF& visible,
                             const MatrixF& hidden_bias, MatrixF* hidden);
// p(v = 1 | h, past) = σ(W h + b̂).
void CrbmVisibleProbabilities(const CrbmParams& crbm, const MatrixF& hidden,
                              const MatrixF& visible_bias, MatrixF* visible);
// F(v | past) = −b̂ᵀv − Σ_j softplus(ĉ_j + W_jᵀ v), every hidden unit summed out.
double CrbmFreeEnergy(const CrbmParams& crbm, const VectorF& visible, const VectorF& past);

// CD-k estimate of the mean gradient over the columns of (v0, past): the positive phase holds the
// control units at `control` (num_control x samples) and uses p(h | v0) for the free units; the
// reconstruction starts from that hidden state (free units sampled) and leaves every unit free.
struct CrbmGradient {
  MatrixF w, a, bp;
  VectorF b, c;
  double squared_error = 0;
};
void CrbmCdGradient(const CrbmParams& crbm, const MatrixF& v0, const MatrixF& past,
                    const MatrixF& control, int k, Rng* rng, CrbmGradient* gradient);

// One training sequence: codes (visible x frames, values in [0, 1]) and its control pattern.
struct CrbmSequence {
  const MatrixF* codes = nullptr;
  VectorF control;
};
struct CrbmShape {
  int order = 3;
  int num_control = 0;
  int num_free_hidden = 0;
};
// Trains on every window (t - order .. t) that lies inside one sequence, in random order; with
// options.past_noise > 0 each window's past is disturbed by fresh Gaussian noise (clamped to
// [0, 1]) while its present frame stays as recorded.
absl::StatusOr<CrbmParams> TrainCrbm(absl::Span<const CrbmSequence> sequences,
                                     const CrbmShape& shape, const CdOptions& options,
                                     const EpochCallback& on_epoch = nullptr);

}  // namespace tdbn::model

#endif  // TDBN_CORE_MODEL_CRBM_H_
