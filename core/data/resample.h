// Frame-rate conversion of motions for the model: angle unwrapping, an anti-alias low-pass
// (windowed sinc) and decimation by an integer factor (CMU 120 fps → 40 fps keeps every 3rd frame).
#ifndef TDBN_CORE_DATA_RESAMPLE_H_
#define TDBN_CORE_DATA_RESAMPLE_H_

#include <vector>

#include "absl/status/statusor.h"
#include "core/mocap/motion.h"
#include "core/mocap/skeleton.h"

namespace tdbn::data {

// Makes every rotation channel continuous in time: each value is shifted by a multiple of 360
// to lie within 180 degrees of the previous frame's (root yaw wraps at +-180 in CMU files).
void UnwrapRotations(const mocap::Skeleton& skeleton, mocap::Motion* motion);

// Symmetric low-pass FIR for decimation by `factor`: Hamming-windowed sinc with cutoff at the new
// Nyquist rate, 4 * factor + 1 taps, unit DC gain. factor 1: the identity {1}.
std::vector<double> LowPassKernel(int factor);

// Unwraps, low-pass filters (edges clamped) and keeps frames 0, k, 2k, ... where
// k = motion.fps / target_fps must be a positive integer. ceil(n / k) frames result.
absl::StatusOr<mocap::Motion> Resample(const mocap::Skeleton& skeleton, const mocap::Motion& motion,
                                       double target_fps);

// Frames [first, end) of `motion` (0-based, at its own rate), INVALID_ARGUMENT if out of range.
absl::StatusOr<mocap::Motion> SliceFrames(const mocap::Motion& motion, int first, int end);

}  // namespace tdbn::data

#endif  // TDBN_CORE_DATA_RESAMPLE_H_
