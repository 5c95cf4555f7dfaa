#include "core/model/rbm.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/model/math.h"

namespace tdbn::model {

absl::Status ValidateCdOptions(const CdOptions& o) {
  auto bad = [](absl::string_view what) {
    return absl::InvalidArgumentError(absl::StrCat("training options: ", what));
  };
  if (o.epochs < 0 || o.epochs > 1000000) return bad("epochs must be in [0, 1e6]");
  if (o.batch_size < 1 || o.batch_size > 1000000) return bad("batch_size must be in [1, 1e6]");
  if (o.cd_k < 1 || o.cd_k > 1000) return bad("cd_k must be in [1, 1000]");
  if (!(o.learning_rate > 0) || !std::isfinite(o.learning_rate)) {
    return bad("learning_rate must be positive and finite");
  }
  for (float m : {o.initial_momentum, o.final_momentum}) {
    if (!(m >= 0 && m < 1)) return bad("momentum must be in [0, 1)");
  }
  if (!(o.weight_decay >= 0) || !std::isfinite(o.weight_decay)) {
    return bad("weight_decay must be >= 0 and finite");
  }
  if (!(o.init_weight_stddev >= 0) || !std::isfinite(o.init_weight_stddev)) {
    return bad("init_weight_stddev must be >= 0 and finite");
  }
  if (!(o.past_noise >= 0 && o.past_noise <= 1)) return bad("past_noise must be in [0, 1]");
  return absl::OkStatus();
}

void RbmHiddenProbabilities(const RbmParams& rbm, const MatrixF& visible, MatrixF* hidden) {
  hidden->resize(rbm.w.cols(), visible.cols());
  hidden->noalias() = rbm.w.transpose() * visible;
  hidden->colwise() += rbm.c;
  SigmoidInPlace(hidden);
}

void RbmVisibleMeans(const RbmParams& rbm, const MatrixF& hidden, MatrixF* visible) {
  visible->resize(rbm.w.rows(), hidden.cols());
  visible->noalias() = rbm.w * hidden;
  visible->colwise() += rbm.b;
}

double RbmFreeEnergy(const RbmParams& rbm, const VectorF& visible) {
  const Eigen::VectorXd v = visible.cast<double>();
  const Eigen::VectorXd x = rbm.w.cast<double>().transpose() * v + rbm.c.cast<double>();
  double energy = 0.5 * (v - rbm.b.cast<double>()).squaredNorm();
  for (int j = 0; j < x.size(); ++j) energy -= Softplus(x(j));
  return energy;
}

void RbmCdGradient(const RbmParams& rbm, const MatrixF& v0, int k, Rng* rng, RbmGradient* g) {
  const float inv_n = 1.0f / static_cast<float>(v0.cols());
  MatrixF h0, hs, v1, h1;
  RbmHiddenProbabilities(rbm, v0, &h0);
  hs = h0;
  for (int step = 0; step < k; ++step) {
    SampleBernoulliInPlace(&hs, rng);
    RbmVisibleMeans(rbm, hs, &v1);
    RbmHiddenProbabilities(rbm, v1, &h1);
    hs = h1;
  }
  g->w.noalias() = (v0 * h0.transpose() - v1 * h1.transpose()) * inv_n;
  g->b = (v0 - v1).rowwise().sum() * inv_n;
  g->c = (h0 - h1).rowwise().sum() * inv_n;
  g->squared_error = static_cast<double>((v0 - v1).squaredNorm());
}

absl::StatusOr<RbmParams> TrainRbm(const MatrixF& data, int num_hidden, const CdOptions& options,
                                   const EpochCallback& on_epoch) {
  if (absl::Status s = ValidateCdOptions(options); !s.ok()) return s;
  if (data.rows() < 1 || data.cols() < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("RBM training data is empty (", data.rows(), " x ", data.cols(), ")"));
  }
  if (num_hidden < 1 || num_hidden > 100000) {
    return absl::InvalidArgumentError(absl::StrCat("RBM num_hidden ", num_hidden, " out of range"));
  }
  if (!data.allFinite()) return absl::InvalidArgumentError("RBM training data has NaN or Inf");

  Rng rng(options.seed);
  const int num_visible = static_cast<int>(data.rows());
  const int num_samples = static_cast<int>(data.cols());
  RbmParams rbm;
  rbm.w.resize(num_visible, num_hidden);
  for (int i = 0; i < rbm.w.size(); ++i)
    rbm.w.data()[i] = options.init_weight_stddev * rng.Normal();
  rbm.b = data.rowwise().mean();
  rbm.c = VectorF::Zero(num_hidden);

  MatrixF dw = MatrixF::Zero(num_visible, num_hidden);
  VectorF db = VectorF::Zero(num_visible), dc = VectorF::Zero(num_hidden);
  std::vector<int> order(num_samples);
  std::iota(order.begin(), order.end(), 0);
  MatrixF batch;
  RbmGradient g;
  for (int epoch = 0; epoch < options.epochs; ++epoch) {
    Shuffle(&order, &rng);
    const float momentum =
        epoch < options.momentum_switch_epoch ? options.initial_momentum : options.final_momentum;
    double squared_error = 0;
    for (int start = 0; start < num_samples; start += options.batch_size) {
      const int n = std::min(options.batch_size, num_samples - start);
      batch.resize(num_visible, n);
      for (int j = 0; j < n; ++j) batch.col(j) = data.col(order[start + j]);
      RbmCdGradient(rbm, batch, options.cd_k, &rng, &g);
      squared_error += g.squared_error;
      dw = momentum * dw + options.learning_rate * (g.w - options.weight_decay * rbm.w);
      db = momentum * db + options.learning_rate * g.b;
      dc = momentum * dc + options.learning_rate * g.c;
      rbm.w += dw;
      rbm.b += db;
      rbm.c += dc;
    }
    if (!rbm.w.allFinite()) {
      return absl::InternalError(
          absl::StrCat("RBM training diverged at epoch ", epoch + 1, "; lower the learning rate"));
    }
    if (on_epoch) {
      on_epoch(
          {epoch + 1, options.epochs,
           static_cast<float>(squared_error / (static_cast<double>(num_samples) * num_visible))});
    }
  }
  return rbm;
}

}  // namespace tdbn::model
