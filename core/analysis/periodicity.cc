#include "core/analysis/periodicity.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "absl/strings/str_cat.h"

namespace tdbn::analysis {
namespace {

// Pearson correlation of a[i] and b[i + lag] over their overlap.
double LaggedCorrelation(const Eigen::VectorXd& a, const Eigen::VectorXd& b, int lag) {
  const Eigen::Index n = a.size();
  const Eigen::Index start_a = lag >= 0 ? 0 : -lag;
  const Eigen::Index start_b = lag >= 0 ? lag : 0;
  const Eigen::Index len = n - std::abs(lag);
  if (len < 2) return 0;
  const Eigen::VectorXd x = a.segment(start_a, len).array() - a.segment(start_a, len).mean();
  const Eigen::VectorXd y = b.segment(start_b, len).array() - b.segment(start_b, len).mean();
  const double denom = std::sqrt(x.squaredNorm() * y.squaredNorm());
  return denom > 0 ? x.dot(y) / denom : 0;
}

// Offset in (-0.5, 0.5) of the vertex of the parabola through (-1, l), (0, c), (1, r).
double ParabolicOffset(double l, double c, double r) {
  const double denom = l - 2 * c + r;
  if (denom >= 0) return 0;  // not a maximum
  const double offset = 0.5 * (l - r) / denom;
  return std::clamp(offset, -0.5, 0.5);
}

absl::Status CheckFinite(const Eigen::Ref<const Eigen::VectorXd>& s, const char* what) {
  if (!s.allFinite()) return absl::InvalidArgumentError(absl::StrCat(what, ": non-finite value"));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Periodicity> DominantPeriod(const Eigen::Ref<const Eigen::VectorXd>& signal,
                                           int min_lag, int max_lag) {
  if (min_lag < 1 || max_lag <= min_lag) {
    return absl::InvalidArgumentError(
        absl::StrCat("DominantPeriod: bad lag range [", min_lag, ", ", max_lag, "]"));
  }
  if (signal.size() < 2 * static_cast<Eigen::Index>(max_lag)) {
    return absl::InvalidArgumentError(
        absl::StrCat("DominantPeriod: signal of ", signal.size(),
                     " samples is shorter than 2 * max_lag = ", 2 * max_lag));
  }
  if (auto s = CheckFinite(signal, "DominantPeriod"); !s.ok()) return s;
  const Eigen::VectorXd x = signal;
  if ((x.array() - x.mean()).abs().maxCoeff() == 0) {
    return absl::InvalidArgumentError("DominantPeriod: constant signal has no period");
  }
  // Autocorrelation for lags min_lag-1 .. max_lag+1 so every candidate has both neighbours.
  std::vector<double> r(max_lag + 2);
  for (int lag = std::max(0, min_lag - 1); lag <= max_lag + 1; ++lag) {
    r[lag] = LaggedCorrelation(x, x, lag);
  }
  // Multiples of the period correlate as well as the period itself (better, when the period is not
  // a whole number of frames): take the shortest lag whose peak is within 10% of the highest.
  std::vector<int> peaks;
  double highest = -2;
  for (int lag = min_lag; lag <= max_lag; ++lag) {
    if (r[lag] >= r[lag - 1] && r[lag] > r[lag + 1]) {
      peaks.push_back(lag);
      highest = std::max(highest, r[lag]);
    }
  }
  int best = -1;
  for (int lag : peaks) {
    if (r[lag] >= highest - 0.1 * std::abs(highest)) {
      best = lag;
      break;
    }
  }
  if (best < 0) {
    return absl::NotFoundError(
        absl::StrCat("DominantPeriod: no autocorrelation peak in [", min_lag, ", ", max_lag, "]"));
  }
  Periodicity p;
  p.period = best + ParabolicOffset(r[best - 1], r[best], r[best + 1]);
  p.strength = r[best];
  return p;
}

absl::StatusOr<double> PhaseDifference(const Eigen::Ref<const Eigen::VectorXd>& a,
                                       const Eigen::Ref<const Eigen::VectorXd>& b, double period) {
  if (!(period >= 2)) {
    return absl::InvalidArgumentError(absl::StrCat("PhaseDifference: bad period ", period));
  }
  if (a.size() != b.size() || static_cast<double>(a.size()) < period + 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("PhaseDifference: signals of ", a.size(), " and ", b.size(),
                     " samples; need equal lengths > period + 2 = ", period + 2));
  }
  if (auto s = CheckFinite(a, "PhaseDifference"); !s.ok()) return s;
  if (auto s = CheckFinite(b, "PhaseDifference"); !s.ok()) return s;
  const Eigen::VectorXd x = a, y = b;
  const int half = static_cast<int>(std::ceil(period / 2));
  int best = 0;
  double best_r = -2;
  for (int lag = -half; lag <= half; ++lag) {
    const double r = LaggedCorrelation(x, y, lag);
    if (r > best_r) best_r = r, best = lag;
  }
  const double lag = best + ParabolicOffset(LaggedCorrelation(x, y, best - 1), best_r,
                                            LaggedCorrelation(x, y, best + 1));
  double phase = std::fmod(lag / period, 1.0);
  if (phase < 0) phase += 1.0;
  if (phase >= 1.0) phase -= 1.0;
  return phase;
}

double CircularDistance(double phase_a, double phase_b) {
  double d = std::fmod(std::abs(phase_a - phase_b), 1.0);
  return d > 0.5 ? 1.0 - d : d;
}

}  // namespace tdbn::analysis
