#include "core/data/resample.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/mocap/rotation.h"

namespace tdbn::data {

void UnwrapRotations(const mocap::Skeleton& skeleton, mocap::Motion* motion) {
  const std::vector<mocap::Channel> channels = skeleton.Channels();
  for (size_t c = 0; c < channels.size() && c < static_cast<size_t>(motion->frames.cols()); ++c) {
    if (!mocap::IsRotation(channels[c].dof)) continue;
    for (int f = 1; f < motion->num_frames(); ++f) {
      motion->frames(f, c) = mocap::UnwrapNear(motion->frames(f, c), motion->frames(f - 1, c));
    }
  }
}

std::vector<double> LowPassKernel(int factor) {
  if (factor <= 1) return {1.0};
  const int half = 2 * factor;
  std::vector<double> taps(2 * half + 1);
  double sum = 0;
  for (int t = -half; t <= half; ++t) {
    const double x = static_cast<double>(t) / factor;
    const double sinc = t == 0 ? 1.0 : std::sin(M_PI * x) / (M_PI * x);
    const double window = 0.54 + 0.46 * std::cos(M_PI * t / (half + 1));
    taps[t + half] = sinc * window;
    sum += taps[t + half];
  }
  for (double& v : taps) v /= sum;
  return taps;
}

absl::StatusOr<mocap::Motion> Resample(const mocap::Skeleton& skeleton, const mocap::Motion& motion,
                                       double target_fps) {
  if (!(target_fps > 0) || !std::isfinite(target_fps) || !(motion.fps > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame rates must be positive (", motion.fps, " -> ", target_fps, ")"));
  }
  const double ratio = motion.fps / target_fps;
  const int factor = static_cast<int>(std::lround(ratio));
  if (factor < 1 || std::abs(ratio - factor) > 1e-6 * ratio) {
    return absl::InvalidArgumentError(absl::StrCat("cannot resample ", motion.fps, " fps to ",
                                                   target_fps,
                                                   " fps: the ratio must be a whole number"));
  }
  if (motion.frames.cols() != skeleton.NumChannels()) {
    return absl::InvalidArgumentError(absl::StrCat("motion has ", motion.frames.cols(),
                                                   " channels, skeleton ", skeleton.NumChannels()));
  }
  mocap::Motion unwrapped = motion;
  UnwrapRotations(skeleton, &unwrapped);
  const int n = unwrapped.num_frames();
  const int out_frames = (n + factor - 1) / factor;
  const std::vector<double> taps = LowPassKernel(factor);
  const int half = static_cast<int>(taps.size()) / 2;
  mocap::Motion out;
  out.fps = target_fps;
  out.frames.setZero(out_frames, unwrapped.frames.cols());
  for (int o = 0; o < out_frames; ++o) {
    const int center = o * factor;
    for (int t = -half; t <= half; ++t) {
      const int src = std::clamp(center + t, 0, n - 1);
      out.frames.row(o) += taps[t + half] * unwrapped.frames.row(src);
    }
  }
  return out;
}

absl::StatusOr<mocap::Motion> SliceFrames(const mocap::Motion& motion, int first, int end) {
  if (end < 0) end = motion.num_frames();
  if (first < 0 || first >= end || end > motion.num_frames()) {
    return absl::InvalidArgumentError(absl::StrCat("frame range [", first, ", ", end,
                                                   ") is outside the motion's ",
                                                   motion.num_frames(), " frames"));
  }
  mocap::Motion out;
  out.fps = motion.fps;
  out.frames = motion.frames.middleRows(first, end - first);
  return out;
}

}  // namespace tdbn::data
