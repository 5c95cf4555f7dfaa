// Rhythm of a signal: its dominant period (cadence) by autocorrelation, and the phase difference
// between two signals of the same rhythm (e.g. left and right hip flexion) by cross-correlation.
#ifndef TDBN_CORE_ANALYSIS_PERIODICITY_H_
#define TDBN_CORE_ANALYSIS_PERIODICITY_H_

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace tdbn::analysis {

struct Periodicity {
  double period = 0;    // frames, refined to sub-frame precision
  double strength = 0;  // normalised autocorrelation at that lag, in [-1, 1]; ~1 = clean rhythm
};

// The dominant period: among local maxima of the normalised autocorrelation of the mean-removed
// signal at lags in [min_lag, max_lag] (frames), the shortest whose value is within 10% of the
// highest (so a multiple of the period is never preferred to the period itself); refined by a
// parabola through the peak and its neighbours. Normalisation divides by the overlap length so long
// lags are not penalised. INVALID_ARGUMENT for a signal shorter than 2 * max_lag, bad lag range,
// non-finite values or a constant signal; NOT_FOUND if no local maximum lies inside the range.
absl::StatusOr<Periodicity> DominantPeriod(const Eigen::Ref<const Eigen::VectorXd>& signal,
                                           int min_lag, int max_lag);

// How far `b` lags behind `a`, as a fraction of `period` in [0, 1): the lag in (-period/2,
// period/2] maximising the normalised cross-correlation corr(a[t], b[t + lag]), refined to
// sub-frame precision, divided by the period and wrapped. Anti-phase signals give ~0.5.
// Both signals must have the same length > period + 2.
absl::StatusOr<double> PhaseDifference(const Eigen::Ref<const Eigen::VectorXd>& a,
                                       const Eigen::Ref<const Eigen::VectorXd>& b, double period);

// Distance between two phases given as fractions of a cycle, in [0, 0.5].
double CircularDistance(double phase_a, double phase_b);

}  // namespace tdbn::analysis

#endif  // TDBN_CORE_ANALYSIS_PERIODICITY_H_
