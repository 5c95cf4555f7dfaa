#include "core/model/crbm.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/model/math.h"

namespace tdbn::model {

void StackPast(const MatrixF& codes, int t, int order, float* past) {
  const Eigen::Index nv = codes.rows();
  for (int k = 1; k <= order; ++k) {
    std::copy_n(codes.col(t - k).data(), nv, past + (k - 1) * nv);
  }
}

void CrbmDynamicBiases(const CrbmParams& crbm, const MatrixF& past, MatrixF* visible_bias,
                       MatrixF* hidden_bias) {
  visible_bias->resize(crbm.a.rows(), past.cols());
  visible_bias->noalias() = crbm.a * past;
  visible_bias->colwise() += crbm.b;
  hidden_bias->resize(crbm.bp.rows(), past.cols());
  hidden_bias->noalias() = crbm.bp * past;
  hidden_bias->colwise() += crbm.c;
}

void CrbmHiddenProbabilities(const CrbmParams& crbm, const MatrixF& visible,
                             const MatrixF& hidden_bias, MatrixF* hidden) {
  hidden->resize(crbm.w.cols(), visible.cols());
  hidden->noalias() = crbm.w.transpose() * visible;
  *hidden += hidden_bias;
  SigmoidInPlace(hidden);
}

void CrbmVisibleProbabilities(const CrbmParams& crbm, const MatrixF& hidden,
                              const MatrixF& visible_bias, MatrixF* visible) {
  visible->resize(crbm.w.rows(), hidden.cols());
  visible->noalias() = crbm.w * hidden;
  *visible += visible_bias;
  SigmoidInPlace(visible);
}

double CrbmFreeEnergy(const CrbmParams& crbm, const VectorF& visible, const VectorF& past) {
  const Eigen::VectorXd v = visible.cast<double>(), p = past.cast<double>();
  const Eigen::VectorXd vb = crbm.a.cast<double>() * p + crbm.b.cast<double>();
  const Eigen::VectorXd hb = crbm.bp.cast<double>() * p + crbm.c.cast<double>();
  const Eigen::VectorXd x = crbm.w.cast<double>().transpose() * v + hb;
  double energy = -vb.dot(v);
  for (int j = 0; j < x.size(); ++j) energy -= Softplus(x(j));
  return energy;
}

void CrbmCdGradient(const CrbmParams& crbm, const MatrixF& v0, const MatrixF& past,
                    const MatrixF& control, int k, Rng* rng, CrbmGradient* g) {
  const int nc = crbm.num_control;
  const int nf = crbm.num_free_hidden;
  const float inv_n = 1.0f / static_cast<float>(v0.cols());
  MatrixF vb, hb, h0, hs, v1, h1;
  CrbmDynamicBiases(crbm, past, &vb, &hb);
  CrbmHiddenProbabilities(crbm, v0, hb, &h0);
  h0.topRows(nc) = control;
  hs = h0;
  for (int step = 0; step < k; ++step) {
    MatrixF free = hs.bottomRows(nf);
    SampleBernoulliInPlace(&free, rng);
    hs.bottomRows(nf) = free;
    if (step > 0) {
      MatrixF controls = hs.topRows(nc);
      SampleBernoulliInPlace(&controls, rng);
      hs.topRows(nc) = controls;
    }
    CrbmVisibleProbabilities(crbm, hs, vb, &v1);
    CrbmHiddenProbabilities(crbm, v1, hb, &h1);
    hs = h1;
  }
  g->w.noalias() = (v0 * h0.transpose() - v1 * h1.transpose()) * inv_n;
  const MatrixF dv = v0 - v1, dh = h0 - h1;
  g->a.noalias() = dv * past.transpose() * inv_n;
  g->bp.noalias() = dh * past.transpose() * inv_n;
  g->b = dv.rowwise().sum() * inv_n;
  g->c = dh.rowwise().sum() * inv_n;
  g->squared_error = static_cast<double>(dv.squaredNorm());
}

absl::StatusOr<CrbmParams> TrainCrbm(absl::Span<const CrbmSequence> sequences,
                                     const CrbmShape& shape, const CdOptions& options,
                                     const EpochCallback& on_epoch) {
  if (absl::Status s = ValidateCdOptions(options); !s.ok()) return s;
  if (shape.order < 1 || shape.order > kMaxOrder) {
    return absl::InvalidArgumentError(absl::StrCat("CRBM order ", shape.order, " out of range"));
  }
  if (shape.num_control < 0 || shape.num_free_hidden < 0 ||
      shape.num_control + shape.num_free_hidden > 100000) {
    return absl::InvalidArgumentError("CRBM hidden unit counts out of range");
  }
  if (sequences.empty()) return absl::InvalidArgumentError("CRBM: no training sequences");
  const int nv = sequences[0].codes ? static_cast<int>(sequences[0].codes->rows()) : 0;
  if (nv < 1) return absl::InvalidArgumentError("CRBM: sequences have no visible units");
  std::vector<std::pair<int, int>> windows;  // (sequence, t)
  for (int s = 0; s < static_cast<int>(sequences.size()); ++s) {
    const CrbmSequence& seq = sequences[s];
    if (!seq.codes || seq.codes->rows() != nv) {
      return absl::InvalidArgumentError(
          absl::StrCat("CRBM: sequence ", s, " does not have ", nv, " visible units"));
    }
    if (seq.control.size() != shape.num_control) {
      return absl::InvalidArgumentError(absl::StrCat("CRBM: sequence ", s, " has a control of ",
                                                     seq.control.size(), " units, expected ",
                                                     shape.num_control));
    }
    if (!seq.codes->allFinite() || !seq.control.allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("CRBM: sequence ", s, " has NaN or Inf"));
    }
    for (int t = shape.order; t < seq.codes->cols(); ++t) windows.emplace_back(s, t);
  }
  if (windows.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("CRBM: no sequence is longer than the order ", shape.order));
  }

  Rng rng(options.seed);
  const int nh = shape.num_control + shape.num_free_hidden;
  const int np = shape.order * nv;
  CrbmParams crbm;
  crbm.order = shape.order;
  crbm.num_control = shape.num_control;
  crbm.num_free_hidden = shape.num_free_hidden;
  auto random = [&](int rows, int cols) {
    MatrixF m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i)
      m.data()[i] = options.init_weight_stddev * rng.Normal();
    return m;
  };
  crbm.w = random(nv, nh);
  crbm.a = random(nv, np);
  crbm.bp = random(nh, np);
  // Visible biases start at the data's log-odds: the autoregressive part then learns the deviation.
  VectorF mean = VectorF::Zero(nv);
  for (const auto& [s, t] : windows) mean += sequences[s].codes->col(t);
  mean /= static_cast<float>(windows.size());
  crbm.b = (mean.array().max(1e-3f).min(1 - 1e-3f) / (1 - mean.array().max(1e-3f).min(1 - 1e-3f)))
               .log()
               .matrix();
  crbm.c = VectorF::Zero(nh);

  MatrixF dw = MatrixF::Zero(nv, nh), da = MatrixF::Zero(nv, np), dbp = MatrixF::Zero(nh, np);
  VectorF db = VectorF::Zero(nv), dc = VectorF::Zero(nh);
  std::vector<int> order(windows.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  MatrixF v0, past, control;
  CrbmGradient g;
  const int num_windows = static_cast<int>(windows.size());
  const float lr = options.learning_rate, decay = options.weight_decay;
  const float past_noise = options.past_noise;
  for (int epoch = 0; epoch < options.epochs; ++epoch) {
    Shuffle(&order, &rng);
    const float momentum =
        epoch < options.momentum_switch_epoch ? options.initial_momentum : options.final_momentum;
    double squared_error = 0;
    for (int start = 0; start < num_windows; start += options.batch_size) {
      const int n = std::min(options.batch_size, num_windows - start);
      v0.resize(nv, n);
      past.resize(np, n);
      control.resize(shape.num_control, n);
      for (int j = 0; j < n; ++j) {
        const auto& [s, t] = windows[order[start + j]];
        v0.col(j) = sequences[s].codes->col(t);
        StackPast(*sequences[s].codes, t, shape.order, past.col(j).data());
        if (past_noise > 0) {  // no draws at 0: models trained without it keep their bits
          for (int i = 0; i < np; ++i) {
            float& x = past(i, j);
            x = std::clamp(x + past_noise * rng.Normal(), 0.0f, 1.0f);
          }
        }
        control.col(j) = sequences[s].control;
      }
      CrbmCdGradient(crbm, v0, past, control, options.cd_k, &rng, &g);
      squared_error += g.squared_error;
      dw = momentum * dw + lr * (g.w - decay * crbm.w);
      da = momentum * da + lr * (g.a - decay * crbm.a);
      dbp = momentum * dbp + lr * (g.bp - decay * crbm.bp);
      db = momentum * db + lr * g.b;
      dc = momentum * dc + lr * g.c;
      crbm.w += dw;
      crbm.a += da;
      crbm.bp += dbp;
      crbm.b += db;
      crbm.c += dc;
    }
    if (!crbm.w.allFinite() || !crbm.a.allFinite() || !crbm.bp.allFinite()) {
      return absl::InternalError(
          absl::StrCat("CRBM training diverged at epoch ", epoch + 1, "; lower the learning rate"));
    }
    if (on_epoch) {
      on_epoch({epoch + 1, options.epochs,
                static_cast<float>(squared_error / (static_cast<double>(num_windows) * nv))});
    }
  }
  return crbm;
}

}  // namespace tdbn::model
