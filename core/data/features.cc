#include "core/data/features.h"

#include <cmath>
#include <optional>

#include "absl/strings/str_cat.h"
#include "core/mocap/rotation.h"

namespace tdbn::data {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

// The root's rotation dofs in order: axes, channel index (root = bone 0, channels 0..), and the
// translation channel of x, y, z. Root-motion layouts guarantee three of each.
struct RootChannels {
  std::array<int, 3> axes = {0, 1, 2};
  std::array<int, 3> rotation = {-1, -1, -1};
  std::array<int, 3> translation = {-1, -1, -1};
  int num_rotations = 0;
};

RootChannels GetRootChannels(const mocap::Skeleton& skeleton) {
  RootChannels r;
  const std::vector<mocap::Dof>& dofs = skeleton.bones[0].dofs;
  for (size_t k = 0; k < dofs.size(); ++k) {
    const int d = static_cast<int>(dofs[k]);
    if (mocap::IsRotation(dofs[k])) {
      if (r.num_rotations < 3) {
        r.axes[r.num_rotations] = d - 3;
        r.rotation[r.num_rotations] = static_cast<int>(k);
        ++r.num_rotations;
      }
    } else {
      r.translation[d] = static_cast<int>(k);
    }
  }
  return r;
}

Eigen::Matrix3d RootRotation(const RootChannels& r, const double* channels) {
  double deg[3] = {0, 0, 0};
  for (int k = 0; k < r.num_rotations; ++k) deg[k] = channels[r.rotation[k]];
  return mocap::EulerRotation(r.axes.data(), deg, r.num_rotations);
}

// Index of joint channel i in Skeleton::Channels(). Layouts rebuilt from a model file may lack
// the channel_index cache, so it is recomputed from (bone, dof) then, without allocating.
int ChannelIndex(const mocap::Skeleton& skeleton, const ChannelLayout& layout, int i) {
  if (layout.channel_index.size() == layout.joint_channels.size()) return layout.channel_index[i];
  const mocap::Channel& c = layout.joint_channels[i];
  if (c.bone < 0 || c.bone >= static_cast<int>(skeleton.bones.size())) return -1;
  int index = 0;
  for (int b = 0; b < c.bone; ++b) index += static_cast<int>(skeleton.bones[b].dofs.size());
  const std::vector<mocap::Dof>& dofs = skeleton.bones[c.bone].dofs;
  for (size_t k = 0; k < dofs.size(); ++k) {
    if (dofs[k] == c.dof) return index + static_cast<int>(k);
  }
  return -1;
}

// The root's ground position and heading one frame on; false (nothing changed) unless the layout
// and the skeleton both have root motion.
bool AdvanceRootState(const RootChannels& r, const ChannelLayout& layout, const float* features,
                      RootState* root) {
  const bool has_root_motion = r.num_rotations == 3 && r.translation[0] >= 0 &&
                               r.translation[1] >= 0 && r.translation[2] >= 0;
  if (!layout.root_motion || !has_root_motion) return false;
  const int base = layout.num_joint_channels();
  const double forward = features[base + static_cast<int>(RootFeature::kForwardVelocity)];
  const double lateral = features[base + static_cast<int>(RootFeature::kLateralVelocity)];
  const Eigen::Vector3d step =
      mocap::AxisRotation(1, root->heading_deg) * Eigen::Vector3d(lateral, 0.0, forward);
  root->position.x() += step.x();
  root->position.z() += step.z();
  root->position.y() = features[base + static_cast<int>(RootFeature::kHeight)];
  root->heading_deg += features[base + static_cast<int>(RootFeature::kHeadingRate)];
  return true;
}

}  // namespace

double HeadingDeg(const Eigen::Matrix3d& root_rotation) {
  const Eigen::Vector3d forward = root_rotation.col(2);
  return std::atan2(forward.x(), forward.z()) * kRadToDeg;
}

RootState RootStateAt(const mocap::Skeleton& skeleton, const double* channels) {
  const RootChannels r = GetRootChannels(skeleton);
  RootState state;
  for (int a = 0; a < 3; ++a) {
    if (r.translation[a] >= 0) state.position[a] = channels[r.translation[a]];
  }
  state.heading_deg = HeadingDeg(RootRotation(r, channels));
  state.has_rotation = true;
  for (int k = 0; k < r.num_rotations; ++k) state.rotation_deg[k] = channels[r.rotation[k]];
  return state;
}

absl::StatusOr<FeatureMatrix> MotionToFeatures(const mocap::Skeleton& skeleton,
                                               const ChannelLayout& layout,
                                               const mocap::Motion& motion) {
  if (motion.frames.cols() != skeleton.NumChannels()) {
    return absl::InvalidArgumentError(absl::StrCat("motion has ", motion.frames.cols(),
                                                   " channels, skeleton ", skeleton.NumChannels()));
  }
  const int n = motion.num_frames();
  std::vector<int> index(layout.num_joint_channels());
  for (int i = 0; i < layout.num_joint_channels(); ++i) {
    index[i] = ChannelIndex(skeleton, layout, i);
    if (index[i] < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("layout channel ", i, " is not in the skeleton"));
    }
  }
  FeatureMatrix features(n, layout.num_features());
  for (int f = 0; f < n; ++f) {
    for (int i = 0; i < layout.num_joint_channels(); ++i) {
      features(f, i) = static_cast<float>(motion.frames(f, index[i]));
    }
  }
  if (!layout.root_motion || n == 0) return features;

  const RootChannels r = GetRootChannels(skeleton);
  // Feature columns of the root rotation channels, in root dof order.
  std::array<int, 3> rotation_feature = {-1, -1, -1};
  for (int i = 0; i < layout.num_joint_channels(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (index[i] == r.rotation[k]) rotation_feature[k] = i;
    }
  }
  for (int k = 0; k < 3; ++k) {
    if (rotation_feature[k] < 0 || r.translation[k] < 0) {
      return absl::InvalidArgumentError(
          "root motion needs the root's tx, ty, tz and three rotations in the layout");
    }
  }
  const int base = layout.num_joint_channels();
  std::vector<double> heading(n);
  std::optional<std::array<double, 3>> previous;
  for (int f = 0; f < n; ++f) {
    const double* ch = motion.frames.row(f).data();
    const Eigen::Matrix3d rotation = RootRotation(r, ch);
    heading[f] = HeadingDeg(rotation);
    if (f > 0) heading[f] = mocap::UnwrapNear(heading[f], heading[f - 1]);
    const Eigen::Matrix3d relative = mocap::AxisRotation(1, -heading[f]) * rotation;
    const std::array<double, 3> angles = mocap::EulerAngles(relative, r.axes, previous);
    previous = angles;
    for (int k = 0; k < 3; ++k) features(f, rotation_feature[k]) = static_cast<float>(angles[k]);
    features(f, base + static_cast<int>(RootFeature::kHeight)) =
        static_cast<float>(ch[r.translation[1]]);
    if (f == 0) continue;
    const double* prev = motion.frames.row(f - 1).data();
    const Eigen::Vector3d step(ch[r.translation[0]] - prev[r.translation[0]], 0.0,
                               ch[r.translation[2]] - prev[r.translation[2]]);
    const Eigen::Vector3d local = mocap::AxisRotation(1, -heading[f - 1]) * step;
    features(f, base + static_cast<int>(RootFeature::kForwardVelocity)) =
        static_cast<float>(local.z());
    features(f, base + static_cast<int>(RootFeature::kLateralVelocity)) =
        static_cast<float>(local.x());
    features(f, base + static_cast<int>(RootFeature::kHeadingRate)) =
        static_cast<float>(heading[f] - heading[f - 1]);
  }
  for (int k = 0; k < 3; ++k) {
    features(0, base + k) = n > 1 ? features(1, base + k) : 0.0f;
  }
  return features;
}

void FeaturesToChannels(const mocap::Skeleton& skeleton, const ChannelLayout& layout,
                        const float* features, RootState* root, double* channels) {
  for (int i = 0; i < layout.num_joint_channels(); ++i) {
    const int index = ChannelIndex(skeleton, layout, i);
    if (index >= 0) channels[index] = features[i];
  }
  const RootChannels r = GetRootChannels(skeleton);
  if (AdvanceRootState(r, layout, features, root)) {
    // The feature vector holds R_rel in the root's channels (just copied); R = Ry(heading) R_rel.
    const Eigen::Matrix3d absolute =
        mocap::AxisRotation(1, root->heading_deg) * RootRotation(r, channels);
    std::optional<std::array<double, 3>> previous;
    if (root->has_rotation) previous = root->rotation_deg;
    const std::array<double, 3> angles = mocap::EulerAngles(absolute, r.axes, previous);
    for (int k = 0; k < r.num_rotations; ++k) channels[r.rotation[k]] = angles[k];
    root->rotation_deg = angles;
    root->has_rotation = true;
  }
  for (int a = 0; a < 3; ++a) {
    if (r.translation[a] >= 0) channels[r.translation[a]] = root->position[a];
  }
}

void AdvanceRoot(const mocap::Skeleton& skeleton, const ChannelLayout& layout,
                 const float* features, RootState* root) {
  if (skeleton.bones.empty()) return;
  AdvanceRootState(GetRootChannels(skeleton), layout, features, root);
}

}  // namespace tdbn::data
