// Synthetic datasets for the model tests: periodic "gaits" over a 10-feature, five-part layout,
// so the pipeline can be exercised without the mocap layer.
#ifndef TDBN_TESTS_MODEL_SYNTHETIC_H_
#define TDBN_TESTS_MODEL_SYNTHETIC_H_

#include <cmath>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/data/dataset.h"
#include "core/model/tdbn.h"

namespace tdbn::model::testing {

// Four strongly correlated features per part (two phases of one oscillation, mixed), as joint
// angles of one limb are; legs and arms in anti-phase. Label i has period periods[i] frames and
// amplitude 1.2 + 0.4 i (about unit variance, as standardised features are).
inline constexpr int kFeatures = 20;

inline data::Dataset PeriodicDataset(const std::vector<int>& periods, int clips_per_label = 2,
                                     int frames = 160) {
  data::Dataset d;
  for (int f = 0; f < kFeatures; ++f) {
    d.layout.joint_channels.push_back({f + 1, mocap::Dof::kRx});
    d.layout.feature_names.push_back(absl::StrCat("f", f));
  }
  for (int p = 0; p < data::kNumBodyParts; ++p)
    d.layout.part_features[p] = {4 * p, 4 * p + 1, 4 * p + 2, 4 * p + 3};
  d.normalizer.mean = Eigen::VectorXf::Zero(kFeatures);
  d.normalizer.stddev = Eigen::VectorXf::Ones(kFeatures);
  const float phase[5] = {0.0f, 3.14159f, 0.0f, 0.0f, 3.14159f};
  for (size_t label = 0; label < periods.size(); ++label) {
    d.labels.push_back(label == 0   ? std::string("walk")
                       : label == 1 ? std::string("run")
                                    : absl::StrCat("label", label));
    for (int c = 0; c < clips_per_label; ++c) {
      data::Clip clip;
      clip.name = absl::StrCat(d.labels.back(), "_", c);
      clip.label = d.labels.back();
      clip.label_index = static_cast<int>(label);
      clip.features.resize(frames, kFeatures);
      const float amplitude = 1.2f + 0.4f * label;
      for (int t = 0; t < frames; ++t) {
        const float x = 6.2831853f * (t + 3 * c) / periods[label];
        for (int p = 0; p < 5; ++p) {
          const float a = amplitude * std::sin(x + phase[p]),
                      b = amplitude * std::cos(x + phase[p]);
          clip.features(t, 4 * p) = a;
          clip.features(t, 4 * p + 1) = b;
          clip.features(t, 4 * p + 2) = 0.7f * (a + b);
          clip.features(t, 4 * p + 3) = 0.9f * a - 0.4f * b;
        }
      }
      d.clips.push_back(std::move(clip));
    }
  }
  return d;
}

inline TrainingConfig SmallConfig(int epochs = 150) {
  TrainingConfig config;
  config.part_hidden = 10;
  config.part_rbm.epochs = epochs;
  config.part_rbm.batch_size = 20;
  config.part_rbm.learning_rate = 0.05f;
  config.crbm.epochs = epochs;
  config.crbm.batch_size = 20;
  config.crbm.learning_rate = 0.05f;
  config.gait_control_units = 8;
  config.control_units_per_motion = 4;
  return config;
}

// Dominant period (frames) of x by the first autocorrelation peak after the first zero crossing.
inline int DominantPeriod(const std::vector<float>& x, int max_lag) {
  double mean = 0;
  for (float v : x) mean += v;
  mean /= x.size();
  auto ac = [&](int lag) {
    double s = 0, n = 0;
    for (size_t t = lag; t < x.size(); ++t) s += (x[t] - mean) * (x[t - lag] - mean);
    for (float v : x) n += (v - mean) * (v - mean);
    return s / std::max(n, 1e-12);
  };
  int lag = 1;
  while (lag < max_lag && ac(lag) > 0) ++lag;
  int best = lag;
  double best_value = -2;
  for (; lag < max_lag; ++lag) {
    const double v = ac(lag);
    if (v > best_value) {
      best_value = v;
      best = lag;
    }
  }
  return best_value > 0.3 ? best : -1;
}

}  // namespace tdbn::model::testing

#endif  // TDBN_TESTS_MODEL_SYNTHETIC_H_
