#include "core/data/dataset.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/data/features.h"
#include "core/data/resample.h"

namespace tdbn::data {

void Normalizer::Standardize(FeatureMatrix* rows) const {
  rows->array().rowwise() -= mean.transpose().array();
  rows->array().rowwise() /= stddev.transpose().array();
}

void Normalizer::Destandardize(FeatureMatrix* rows) const {
  rows->array().rowwise() *= stddev.transpose().array();
  rows->array().rowwise() += mean.transpose().array();
}

int Dataset::num_frames() const {
  int n = 0;
  for (const Clip& clip : clips) n += static_cast<int>(clip.features.rows());
  return n;
}

std::vector<FrameRef> TrainingWindows(const Dataset& dataset, int order) {
  std::vector<FrameRef> windows;
  if (order < 0) return windows;
  for (size_t c = 0; c < dataset.clips.size(); ++c) {
    for (int f = order; f < dataset.clips[c].features.rows(); ++f) {
      windows.push_back({static_cast<int>(c), f});
    }
  }
  return windows;
}

absl::StatusOr<Dataset> BuildDataset(const std::vector<ClipSource>& sources,
                                     const DatasetOptions& options) {
  if (sources.empty()) return absl::InvalidArgumentError("no clips");
  if (!(options.stddev_floor > 0) || !std::isfinite(options.stddev_floor)) {
    return absl::InvalidArgumentError("stddev_floor must be positive");
  }
  for (const ClipSource& s : sources) {
    if (s.skeleton == nullptr || s.motion == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat("clip '", s.name, "' has no skeleton/motion"));
    }
  }
  const mocap::Skeleton& skeleton = *sources[0].skeleton;
  absl::StatusOr<ChannelLayout> layout = MakeLayout(skeleton, options.root_motion);
  if (!layout.ok()) return layout.status();

  Dataset dataset;
  dataset.layout = *std::move(layout);
  dataset.fps = options.fps;
  for (const ClipSource& s : sources) {
    auto fail = [&](const absl::Status& status) {
      return absl::Status(status.code(), absl::StrCat("clip '", s.name, "': ", status.message()));
    };
    if (s.label.empty()) return fail(absl::InvalidArgumentError("empty label"));
    if (s.skeleton != sources[0].skeleton) {
      if (absl::Status st = CheckCompatible(skeleton, *s.skeleton); !st.ok()) return fail(st);
    }
    absl::StatusOr<mocap::Motion> slice = SliceFrames(*s.motion, s.first_frame, s.end_frame);
    if (!slice.ok()) return fail(slice.status());
    absl::StatusOr<mocap::Motion> resampled = Resample(*s.skeleton, *slice, options.fps);
    if (!resampled.ok()) return fail(resampled.status());
    absl::StatusOr<FeatureMatrix> features =
        MotionToFeatures(*s.skeleton, dataset.layout, *resampled);
    if (!features.ok()) return fail(features.status());
    if (!features->allFinite()) return fail(absl::InvalidArgumentError("non-finite features"));

    Clip clip;
    clip.name = s.name;
    clip.label = s.label;
    auto it = std::find(dataset.labels.begin(), dataset.labels.end(), s.label);
    clip.label_index = static_cast<int>(it - dataset.labels.begin());
    if (it == dataset.labels.end()) dataset.labels.push_back(s.label);
    clip.features = *std::move(features);
    dataset.clips.push_back(std::move(clip));
  }

  // Statistics over every frame of every clip, in double to keep the sums exact enough.
  const int dims = dataset.layout.num_features();
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(dims), sum_sq = Eigen::VectorXd::Zero(dims);
  const double count = dataset.num_frames();
  for (const Clip& clip : dataset.clips) {
    sum += clip.features.cast<double>().colwise().sum().transpose();
  }
  const Eigen::VectorXd mean = sum / count;
  for (const Clip& clip : dataset.clips) {
    const Eigen::MatrixXd centered = clip.features.cast<double>().rowwise() - mean.transpose();
    sum_sq += centered.array().square().colwise().sum().matrix().transpose();
  }
  dataset.normalizer.mean = mean.cast<float>();
  dataset.normalizer.stddev = (sum_sq / count)
                                  .cwiseSqrt()
                                  .cwiseMax(static_cast<double>(options.stddev_floor))
                                  .cast<float>();
  for (Clip& clip : dataset.clips) dataset.normalizer.Standardize(&clip.features);
  return dataset;
}

}  // namespace tdbn::data
