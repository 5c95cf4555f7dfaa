// Rotation helpers shared by ASF/AMC kinematics and BVH export: axis rotations, Euler angles in a
// given application order, and continuity-preserving (unwrapped) decomposition.
#ifndef TDBN_CORE_MOCAP_ROTATION_H_
#define TDBN_CORE_MOCAP_ROTATION_H_

#include <Eigen/Core>
#include <array>
#include <optional>

namespace tdbn::mocap {

// Rotation by `deg` degrees about axis 0 (x), 1 (y) or 2 (z).
Eigen::Matrix3d AxisRotation(int axis, double deg);

// Euler rotation applied about axes[0] first, then axes[1], ... : M = R(axes[n-1]) * ... *
// R(axes[0]). This is the ASF convention: order "XYZ" (or dofs "rx ry rz") is M = Rz * Ry * Rx.
Eigen::Matrix3d EulerRotation(const int* axes, const double* deg, int n);
inline Eigen::Matrix3d EulerRotation(const std::array<int, 3>& axes,
                                     const std::array<double, 3>& deg) {
  return EulerRotation(axes.data(), deg.data(), 3);
}

// Inverse of EulerRotation for three distinct axes: angles (degrees, indexed like `axes`) with
// R = R(axes[2]) * R(axes[1]) * R(axes[0]). With `previous`, of the two equivalent solutions the
// one closest to `previous` is returned, each angle shifted by multiples of 360 to lie nearest to
// it, so that curves decomposed frame by frame stay continuous.
std::array<double, 3> EulerAngles(const Eigen::Matrix3d& r, const std::array<int, 3>& axes,
                                  const std::optional<std::array<double, 3>>& previous);

// `deg` shifted by a multiple of 360 to lie within 180 of `reference`.
double UnwrapNear(double deg, double reference);
// Wraps into (-180, 180].
double WrapDegrees(double deg);

}  // namespace tdbn::mocap

#endif  // TDBN_CORE_MOCAP_ROTATION_H_
