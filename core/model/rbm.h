// Gaussian-Bernoulli RBM (unit-variance visible units): conditionals, free energy, the CD-k
// gradient and minibatch training. Samples are matrix columns (features x samples).
#ifndef TDBN_CORE_MODEL_RBM_H_
#define TDBN_CORE_MODEL_RBM_H_

#include <cstdint>
#include <functional>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/model/model.h"
#include "core/model/random.h"

namespace tdbn::model {

// Minibatch contrastive divergence with momentum and L2 weight decay (weights only, not biases).
struct CdOptions {
  int epochs = 300;
  int batch_size = 100;
  int cd_k = 1;
  float learning_rate = 1e-2f;
  float initial_momentum = 0.5f;
  float final_momentum = 0.9f;
  int momentum_switch_epoch = 5;  // epochs [0, switch) use initial_momentum
  float weight_decay = 2e-4f;
  float init_weight_stddev = 0.01f;
  // CRBM only: sigma of Gaussian noise on the conditioning past (see recipe.proto, past_noise).
  float past_noise = 0;
  uint64_t seed = 1;
};
absl::Status ValidateCdOptions(const CdOptions& options);

// Reported after every epoch; reconstruction_error is the mean squared difference between the
// data and its one-step (mean) reconstruction, per unit and sample.
struct EpochReport {
  int epoch = 0;  // 1-based
  int epochs = 0;
  float reconstruction_error = 0;
};
using EpochCallback = std::function<void(const EpochReport&)>;

// p(h = 1 | v) = σ(Wᵀ v + c), column by column.
void RbmHiddenProbabilities(const RbmParams& rbm, const MatrixF& visible, MatrixF* hidden);
// E[v | h] = W h + b.
void RbmVisibleMeans(const RbmParams& rbm, const MatrixF& hidden, MatrixF* visible);
// F(v) = ½|v − b|² − Σ_j softplus(c_j + W_jᵀ v); p(v) ∝ exp(−F(v)).
double RbmFreeEnergy(const RbmParams& rbm, const VectorF& visible);

// The CD-k estimate of the mean log-likelihood gradient over the columns of `visible` (no weight
// decay): positive statistics from p(h | v), negative from k alternations of a binary hidden
// sample and the mean visible reconstruction. Also returns the reconstruction's squared error sum.
struct RbmGradient {
  MatrixF w;
  VectorF b;
  VectorF c;
  double squared_error = 0;
};
void RbmCdGradient(const RbmParams& rbm, const MatrixF& visible, int k, Rng* rng,
                   RbmGradient* gradient);

// Trains an RBM with `num_hidden` units on the columns of `data` (visible x samples), visiting
// samples in a fresh random order each epoch. Deterministic for a given seed.
absl::StatusOr<RbmParams> TrainRbm(const MatrixF& data, int num_hidden, const CdOptions& options,
                                   const EpochCallback& on_epoch = nullptr);

}  // namespace tdbn::model

#endif  // TDBN_CORE_MODEL_RBM_H_
