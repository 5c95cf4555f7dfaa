#include "core/analysis/npss.h"

#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"

namespace tdbn::analysis {

absl::StatusOr<Eigen::MatrixXd> PowerSpectra(const Eigen::Ref<const Eigen::MatrixXd>& frames,
                                             const SpectrumOptions& options) {
  const int n = options.window;
  if (n < 4 || !(options.fps > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("PowerSpectra: bad window ", n, " or fps ", options.fps));
  }
  if (frames.rows() < n) {
    return absl::InvalidArgumentError(
        absl::StrCat("PowerSpectra: ", frames.rows(), " frames are fewer than one window of ", n));
  }
  if (!frames.allFinite()) return absl::InvalidArgumentError("PowerSpectra: non-finite value");
  const int bins = n / 2 + 1;
  // Real DFT as two matrix products: spectra of all channels of a segment at once.
  Eigen::MatrixXd cos_basis(bins, n), sin_basis(bins, n);
  Eigen::VectorXd hann(n);
  for (int t = 0; t < n; ++t) {
    hann(t) = 0.5 - 0.5 * std::cos(2 * std::numbers::pi * t / n);
    for (int j = 0; j < bins; ++j) {
      const double angle = 2 * std::numbers::pi * j * t / n;
      cos_basis(j, t) = std::cos(angle);
      sin_basis(j, t) = std::sin(angle);
    }
  }
  Eigen::MatrixXd power = Eigen::MatrixXd::Zero(bins, frames.cols());
  int segments = 0;
  for (Eigen::Index start = 0; start + n <= frames.rows(); start += n / 2, ++segments) {
    Eigen::MatrixXd seg = frames.middleRows(start, n);
    seg.rowwise() -= seg.colwise().mean();
    seg = hann.asDiagonal() * seg;
    power +=
        (cos_basis * seg).array().square().matrix() + (sin_basis * seg).array().square().matrix();
  }
  return Eigen::MatrixXd(power / segments);
}

absl::StatusOr<double> Npss(const Eigen::Ref<const Eigen::MatrixXd>& real,
                            const Eigen::Ref<const Eigen::MatrixXd>& generated,
                            const SpectrumOptions& options) {
  if (real.cols() != generated.cols()) {
    return absl::InvalidArgumentError(
        absl::StrCat("Npss: real has ", real.cols(), " channels, generated ", generated.cols()));
  }
  auto real_power = PowerSpectra(real, options);
  if (!real_power.ok()) return real_power.status();
  auto gen_power = PowerSpectra(generated, options);
  if (!gen_power.ok()) return gen_power.status();
  const double bin_hz = options.fps / options.window;
  double weighted = 0, total_weight = 0;
  for (Eigen::Index c = 0; c < real.cols(); ++c) {
    const double real_total = real_power->col(c).sum();
    const double gen_total = gen_power->col(c).sum();
    if (real_total <= 0 && gen_total <= 0) continue;
    double emd;
    if (real_total <= 0 || gen_total <= 0) {
      emd = 0.5 * options.fps;  // one side is flat: as far apart as spectra can be
    } else {
      double cum_real = 0, cum_gen = 0, sum = 0;
      for (Eigen::Index j = 0; j < real_power->rows(); ++j) {
        cum_real += (*real_power)(j, c) / real_total;
        cum_gen += (*gen_power)(j, c) / gen_total;
        sum += std::abs(cum_real - cum_gen);
      }
      emd = sum * bin_hz;
    }
    weighted += real_total * emd;
    total_weight += real_total;
  }
  if (total_weight <= 0) return absl::InvalidArgumentError("Npss: the real motion has no power");
  return weighted / total_weight;
}

}  // namespace tdbn::analysis
