#include "core/analysis/trajectory.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"

namespace tdbn::analysis {

double DistanceToClosedPolyline(const Eigen::Ref<const Eigen::VectorXd>& point,
                                const Eigen::Ref<const Eigen::MatrixXd>& loop) {
  double best = std::numeric_limits<double>::infinity();
  const Eigen::Index n = loop.rows();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::VectorXd p0 = loop.row(i).transpose();
    const Eigen::VectorXd p1 = loop.row((i + 1) % n).transpose();
    const Eigen::VectorXd seg = p1 - p0;
    const double len2 = seg.squaredNorm();
    const double t = len2 > 0 ? std::clamp((point - p0).dot(seg) / len2, 0.0, 1.0) : 0.0;
    best = std::min(best, (point - (p0 + t * seg)).norm());
  }
  return best;
}

double Diameter(const Eigen::Ref<const Eigen::MatrixXd>& points) {
  double best = 0;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    for (Eigen::Index j = i + 1; j < points.rows(); ++j) {
      best = std::max(best, (points.row(i) - points.row(j)).norm());
    }
  }
  return best;
}

absl::StatusOr<Eigen::MatrixXd> AverageCycle(const Eigen::Ref<const Eigen::MatrixXd>& trajectory,
                                             double period, int samples) {
  if (!(period >= 2) || samples < 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("AverageCycle: bad period ", period, " or sample count ", samples));
  }
  const int cycles = static_cast<int>(std::floor((trajectory.rows() - 1) / period));
  if (cycles < 1) {
    return absl::InvalidArgumentError(absl::StrCat("AverageCycle: ", trajectory.rows(),
                                                   " frames hold no full cycle of ", period));
  }
  Eigen::MatrixXd mean = Eigen::MatrixXd::Zero(samples, trajectory.cols());
  for (int c = 0; c < cycles; ++c) {
    for (int s = 0; s < samples; ++s) {
      const double t = (c + static_cast<double>(s) / samples) * period;
      const Eigen::Index i0 = static_cast<Eigen::Index>(std::floor(t));
      const Eigen::Index i1 = std::min<Eigen::Index>(i0 + 1, trajectory.rows() - 1);
      const double w = t - static_cast<double>(i0);
      mean.row(s) += (1 - w) * trajectory.row(i0) + w * trajectory.row(i1);
    }
  }
  return Eigen::MatrixXd(mean / cycles);
}

}  // namespace tdbn::analysis
