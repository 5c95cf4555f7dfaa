// Behaviour on the shipped data: a TDBN trained on subject 35's walks and runs (fewer epochs than
// the recipe, so that it runs in seconds) regenerates each gait with the training clips' cadence
// and hip range. Cadence = dominant period of left-hip flexion by autocorrelation.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/data/clip_library.h"
#include "core/data/dataset.h"
#include "core/model/generator.h"
#include "core/model/tdbn.h"
#include "tests/model/synthetic.h"

namespace tdbn::model {
namespace {

using testing::DominantPeriod;

std::vector<data::ClipFile> Subject35() {
  std::vector<data::ClipFile> files;
  auto add = [&](int trial, const char* label) {
    data::ClipFile f;
    f.skeleton_path = "data/cmu/35.asf";
    f.motion_path = absl::StrFormat("data/cmu/35_%02d.amc", trial);
    f.label = label;
    files.push_back(f);
  };
  for (int t = 1; t <= 16; ++t) add(t, "walk");
  for (int t = 28; t <= 34; ++t) add(t, "walk");
  for (int t = 17; t <= 26; ++t) add(t, "run");
  return files;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

struct GaitStats {
  double period = 0;  // frames
  double range = 0;   // degrees, 5th..95th percentile
};

GaitStats Measure(const std::vector<float>& hip) {
  const int max_lag = std::min(70, static_cast<int>(hip.size()) - 12);
  std::vector<float> sorted = hip;
  std::sort(sorted.begin(), sorted.end());
  return {static_cast<double>(DominantPeriod(hip, max_lag)),
          sorted[sorted.size() * 95 / 100] - sorted[sorted.size() * 5 / 100]};
}

TEST(BehaviourTest, GeneratedWalkAndRunMatchTrainingCadenceAndRange) {
  absl::StatusOr<data::ClipLibrary> library = data::LoadClipSources(Subject35());
  ASSERT_TRUE(library.ok()) << library.status();
  absl::StatusOr<data::Dataset> dataset = data::BuildDataset(library->sources(), {});
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  const auto& names = dataset->layout.feature_names;
  const int hip =
      static_cast<int>(std::find(names.begin(), names.end(), "lfemur.rx") - names.begin());
  ASSERT_LT(hip, static_cast<int>(names.size()));

  // The training clips' own cadence and range, per label (medians over clips).
  std::map<std::string, std::vector<double>> periods, ranges;
  for (const data::Clip& clip : dataset->clips) {
    std::vector<float> x(clip.features.rows());
    for (int t = 0; t < clip.features.rows(); ++t) {
      x[t] =
          clip.features(t, hip) * dataset->normalizer.stddev(hip) + dataset->normalizer.mean(hip);
    }
    if (x.size() < 48) continue;
    const GaitStats s = Measure(x);
    if (s.period > 0) periods[clip.label].push_back(s.period);
    ranges[clip.label].push_back(s.range);
  }

  TrainingConfig config;
  // The part RBMs keep the recipe's 300 epochs (they are cheap, and with fewer the codes underfit
  // and the walk decays to a fixed point, as the notes found for a low learning rate); the CRBM,
  // which is most of the cost, gets 100 instead of 300 (same cadence, a third of the time).
  config.part_rbm.epochs = 300;
  config.crbm.epochs = 100;

  absl::StatusOr<Model> trained = TrainTdbn(*dataset, config);
  ASSERT_TRUE(trained.ok()) << trained.status();
  trained->skeleton = library->skeleton();
  auto model = std::make_shared<const Model>(*std::move(trained));

  std::map<std::string, double> generated_period;
  for (const std::string label : {"walk", "run"}) {
    GeneratorOptions options;
    options.start_clip = label;
    options.start_frame = 10;
    absl::StatusOr<Generator> g = Generator::Create(model, options);
    ASSERT_TRUE(g.ok()) << g.status();
    const VectorF control = *ControlPattern(*model, Named(label));
    std::vector<float> x;
    Frame frame;
    for (int t = 0; t < 400 + 80; ++t) {  // 10 s after a 2 s settling time
      ASSERT_TRUE(g->Step(control, &frame).ok());
      ASSERT_EQ(frame.channels.size(), 62u);
      if (t >= 80) x.push_back(frame.joint_angles_deg[hip]);
    }
    const GaitStats generated = Measure(x);
    const double real_period = Median(periods[label]), real_range = Median(ranges[label]);
    std::printf(
        "%s: generated period %.0f frames, hip range %.1f deg; training %.0f frames, %.1f deg\n",
        label.c_str(), generated.period, generated.range, real_period, real_range);
    // Tolerances: the notes' reference implementation regenerated the walk at 44 frames (real 44)
    // and the run at ~33 (real 28, +18%), its hip swing a little shallower than the real one.
    // So: cadence within 20% of the training clips' median, swing between 0.6x and 1.4x.
    EXPECT_NEAR(generated.period, real_period, 0.2 * real_period) << label;
    EXPECT_GT(generated.range, 0.6 * real_range) << label;
    EXPECT_LT(generated.range, 1.4 * real_range) << label;
    generated_period[label] = generated.period;
  }
  // Two distinct gaits: the run is faster than the walk.
  EXPECT_LT(generated_period["run"], generated_period["walk"]);
}

}  // namespace
}  // namespace tdbn::model
