// Geometry of state-space trajectories (rows = time, columns = e.g. PCA coordinates): distance to a
// reference loop, the loop's size, and the average cycle of a periodic trajectory.
#ifndef TDBN_CORE_ANALYSIS_TRAJECTORY_H_
#define TDBN_CORE_ANALYSIS_TRAJECTORY_H_

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace tdbn::analysis {

// Shortest Euclidean distance from `point` to the closed polyline through the rows of `loop`
// (the last row joins the first). `loop` needs >= 2 rows of point.size() columns.
double DistanceToClosedPolyline(const Eigen::Ref<const Eigen::VectorXd>& point,
                                const Eigen::Ref<const Eigen::MatrixXd>& loop);

// The largest distance between any two rows: a loop's size, so tolerances can be relative to it.
double Diameter(const Eigen::Ref<const Eigen::MatrixXd>& points);

// The mean cycle of a trajectory that repeats every `period` frames (sub-frame allowed): each full
// cycle is resampled at `samples` equally spaced phases by linear interpolation, and the cycles are
// averaged. INVALID_ARGUMENT unless the trajectory holds at least one full cycle.
absl::StatusOr<Eigen::MatrixXd> AverageCycle(const Eigen::Ref<const Eigen::MatrixXd>& trajectory,
                                             double period, int samples);

}  // namespace tdbn::analysis

#endif  // TDBN_CORE_ANALYSIS_TRAJECTORY_H_
