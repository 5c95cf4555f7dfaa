#include "core/mocap/rotation.h"

#include <Eigen/Geometry>
#include <cmath>

namespace tdbn::mocap {
namespace {
constexpr double kDegToRad = M_PI / 180.0;
constexpr double kRadToDeg = 180.0 / M_PI;
}  // namespace

Eigen::Matrix3d AxisRotation(int axis, double deg) {
  return Eigen::AngleAxisd(deg * kDegToRad, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
}

Eigen::Matrix3d EulerRotation(const int* axes, const double* deg, int n) {
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  for (int i = 0; i < n; ++i) m = AxisRotation(axes[i], deg[i]) * m;
  return m;
}

double UnwrapNear(double deg, double reference) {
  return deg - 360.0 * std::round((deg - reference) / 360.0);
}

double WrapDegrees(double deg) {
  double w = std::remainder(deg, 360.0);
  return w <= -180.0 ? w + 360.0 : w;
}

std::array<double, 3> EulerAngles(const Eigen::Matrix3d& r, const std::array<int, 3>& axes,
                                  const std::optional<std::array<double, 3>>& previous) {
  // Eigen: r = R(a0)(e0) * R(a1)(e1) * R(a2)(e2), so a0 is the axis applied last.
  const Eigen::Vector3d e = r.eulerAngles(axes[2], axes[1], axes[0]) * kRadToDeg;
  std::array<double, 3> first = {e[2], e[1], e[0]};
  // Without history, prefer the solution with the smallest angles (Eigen's puts the outer angle
  // in [0, 180], which would start small negative rotations on the far branch).
  const std::array<double, 3> reference = previous ? *previous : std::array<double, 3>{0, 0, 0};
  // The other Tait-Bryan solution: (outer + 180, 180 - middle, inner + 180).
  std::array<double, 3> second = {e[2] + 180.0, 180.0 - e[1], e[0] + 180.0};
  double cost[2] = {0, 0};
  std::array<double, 3>* candidates[2] = {&first, &second};
  for (int c = 0; c < 2; ++c) {
    for (int i = 0; i < 3; ++i) {
      double& a = (*candidates[c])[i];
      a = UnwrapNear(a, reference[i]);
      cost[c] += std::abs(a - reference[i]);
    }
  }
  return cost[1] < cost[0] ? second : first;
}

}  // namespace tdbn::mocap
