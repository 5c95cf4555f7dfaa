// Clips of motion turned into the model's training tensors: features at the model's frame rate,
// standardised, labelled, with clip boundaries kept so that no training window spans two clips.
#ifndef TDBN_CORE_DATA_DATASET_H_
#define TDBN_CORE_DATA_DATASET_H_

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/data/layout.h"
#include "core/mocap/motion.h"
#include "core/mocap/skeleton.h"

namespace tdbn::data {

using FeatureMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Per-feature mean and standard deviation over the training frames (std floored), so that Gaussian
// visible units see unit variance. Travels with the model.
struct Normalizer {
  Eigen::VectorXf mean;
  Eigen::VectorXf stddev;

  void Standardize(FeatureMatrix* rows) const;
  void Destandardize(FeatureMatrix* rows) const;
};

// One labelled clip, possibly a frame range of a longer capture.
struct ClipSource {
  std::string name;                           // e.g. "35_01" or "13_29[1921:2700]"
  std::string label;                          // "walk", "run", "bend", ...
  const mocap::Skeleton* skeleton = nullptr;  // the capture's own skeleton
  const mocap::Motion* motion = nullptr;      // at its capture rate
  int first_frame = 0;                        // 0-based, inclusive, at the capture rate
  int end_frame = -1;                         // exclusive; -1 = to the end
};

struct Clip {
  std::string name;
  std::string label;
  int label_index = 0;     // index into Dataset::labels
  FeatureMatrix features;  // frames x layout.num_features(), standardised
};

struct DatasetOptions {
  double fps = 40.0;  // target rate; the source is low-pass filtered before decimation
  bool root_motion = true;
  float stddev_floor = 0.5f;  // degrees (or units); keeps near-constant channels finite
};

struct Dataset {
  ChannelLayout layout;
  Normalizer normalizer;
  std::vector<std::string> labels;  // in first-seen order
  std::vector<Clip> clips;
  double fps = 40.0;

  int num_frames() const;
};

// Training windows of `order` + 1 consecutive frames (order past frames + the current one) that lie
// inside one clip: (clip index, frame index of the current frame, >= order).
struct FrameRef {
  int clip = 0;
  int frame = 0;
};
std::vector<FrameRef> TrainingWindows(const Dataset& dataset, int order);

// Builds the dataset. The first source's skeleton defines the layout; every other source must be
// compatible with it. Statistics are computed over all frames of all clips.
absl::StatusOr<Dataset> BuildDataset(const std::vector<ClipSource>& sources,
                                     const DatasetOptions& options);

// Unstandardised features (one row) back to the skeleton's channel values (canonical order, all
// channels including root translation), integrating the root's ground position and heading across
// calls through `root`. In paper-exact layouts the root stays at its rest position.
// In root-motion layouts the state is the previous frame's root (FeaturesToChannels advances it to
// the current one); see RootStateAt() in features.h to continue a captured trajectory.
struct RootState {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // ASF units, world frame (y up)
  double heading_deg = 0;                              // yaw about +y
  // Root rotation channels last written (root dof order), so that successive frames decompose to
  // continuous Euler curves. Unset on the first call.
  bool has_rotation = false;
  std::array<double, 3> rotation_deg = {0, 0, 0};
};
void FeaturesToChannels(const mocap::Skeleton& skeleton, const ChannelLayout& layout,
                        const float* features, RootState* root, double* channels);

// FeaturesToChannels' update of `root.position` and `root.heading_deg` alone, with the same
// arithmetic: for a caller that sends joint angles and the root's path but no channel vector, it
// saves the Euler composition and decomposition. (`root.rotation_deg` is left as it was.)
void AdvanceRoot(const mocap::Skeleton& skeleton, const ChannelLayout& layout,
                 const float* features, RootState* root);

}  // namespace tdbn::data

#endif  // TDBN_CORE_DATA_DATASET_H_
