// Speed of the model: one generator step, batched steps at 1 / 64 / 1024 streams, and training
// on a default-sized dataset. Random weights of the default shapes (150 visible, order 3 → 450
// past, 30 control units; parts of 25/12/12/7/7 features → 30 hidden each).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "core/data/layout.h"
#include "core/mocap/asf.h"
#include "core/model/generator.h"
#include "core/model/random.h"
#include "core/model/tdbn.h"

namespace tdbn::model {
namespace {

constexpr int kPartFeatures[data::kNumBodyParts] = {25, 12, 12, 7, 7};
constexpr int kHidden = 30, kOrder = 3, kControl = 30;

MatrixF Random(int rows, int cols, float sigma, Rng* rng) {
  MatrixF m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = sigma * rng->Normal();
  return m;
}

data::ChannelLayout DefaultLayout() {
  data::ChannelLayout layout;
  int f = 0;
  for (int p = 0; p < data::kNumBodyParts; ++p) {
    for (int i = 0; i < kPartFeatures[p]; ++i) layout.part_features[p].push_back(f++);
  }
  layout.root_motion = true;  // 59 joint channels + 4 root features = 63
  for (int i = 0; i < f - data::kNumRootFeatures; ++i) {
    layout.joint_channels.push_back({1 + i / 3, mocap::Dof::kRx});
  }
  return layout;
}

// With `with_skeleton`, the real subject-35 skeleton and layout, so that a step includes the
// features-to-channels conversion (root integration, Euler decomposition).
// `groups` = 0: the paper's two-gait control layer (30 units, walk all 0, run all 1); 3: the
// default recipe's (walk, run and bend, one group of 30 units each).
std::shared_ptr<const Model> RandomModel(int num_free_hidden, bool with_skeleton = false,
                                         int groups = 0) {
  Rng rng(1);
  Model m;
  m.layout = DefaultLayout();
  if (with_skeleton) {
    absl::StatusOr<mocap::Skeleton> skeleton = mocap::ReadAsfFile("data/cmu/35.asf");
    absl::StatusOr<data::ChannelLayout> layout =
        skeleton.ok() ? data::MakeLayout(*skeleton, true) : skeleton.status();
    if (layout.ok()) {
      m.skeleton = *skeleton;
      m.layout = *layout;
    } else {
      std::fprintf(stderr, "run from the repository root: %s\n",
                   layout.status().ToString().c_str());
    }
  }
  const int nf = m.layout.num_features();
  m.normalizer.mean = VectorF::Zero(nf);
  m.normalizer.stddev = VectorF::Ones(nf);
  for (int p = 0; p < data::kNumBodyParts; ++p) {
    const int rows = static_cast<int>(m.layout.part_features[p].size());
    m.parts[p] = {Random(rows, kHidden, 0.1f, &rng), VectorF::Zero(rows), VectorF::Zero(kHidden)};
  }
  const int num_control = groups == 0 ? kControl : groups * kControl;
  const int nv = data::kNumBodyParts * kHidden, nh = num_control + num_free_hidden;
  m.crbm.order = kOrder;
  m.crbm.num_control = num_control;
  m.crbm.num_free_hidden = num_free_hidden;
  m.crbm.w = Random(nv, nh, 0.05f, &rng);
  m.crbm.a = Random(nv, kOrder * nv, 0.05f, &rng);
  m.crbm.bp = Random(nh, kOrder * nv, 0.05f, &rng);
  m.crbm.b = VectorF::Zero(nv);
  m.crbm.c = VectorF::Zero(nh);
  if (groups == 0) {
    m.controls = {{"walk", VectorF::Zero(kControl)}, {"run", VectorF::Ones(kControl)}};
  } else {
    const char* names[] = {"walk", "run", "bend"};
    for (int g = 0; g < groups; ++g) {
      VectorF pattern = VectorF::Zero(num_control);
      pattern.segment(g * kControl, kControl).setOnes();
      m.controls.push_back({names[g % 3], pattern});
    }
  }
  MatrixF codes(nv, 100);
  for (Eigen::Index i = 0; i < codes.size(); ++i) codes.data()[i] = rng.Uniform();
  m.seed_clips = {{"walk_0", "walk", codes}};
  if (absl::Status s = m.Validate(); !s.ok()) std::fprintf(stderr, "%s\n", s.ToString().c_str());
  return std::make_shared<const Model>(std::move(m));
}

// Multiply-accumulates per generated frame: A past (nv x np), the control or Gibbs products, and
// the part decoders.
double MacsPerStep(const Model& m, int gibbs_steps, bool inferred_control = false) {
  const double nv = m.code_size(), np = m.crbm.order * nv, nc = m.crbm.num_control,
               nf = m.crbm.num_free_hidden, sampled = inferred_control ? nc + nf : nf;
  double macs = nv * np + sampled * np;
  macs += sampled == 0 ? nv * nc : gibbs_steps * (nv * sampled + nv * (nc + nf));
  for (const RbmParams& part : m.parts) macs += static_cast<double>(part.w.size());
  return macs;
}

void BM_Step(benchmark::State& state) {
  auto model = RandomModel(static_cast<int>(state.range(0)), state.range(1) != 0);
  GeneratorOptions options;
  options.feedback_noise = state.range(2) ? 0.05f : 0.0f;
  Generator g = *Generator::Create(model, options);
  const VectorF control = *ControlPattern(*model, Gait(0.3f));
  Frame frame;
  for (auto _ : state) {
    benchmark::DoNotOptimize(g.Step(control, &frame));
    benchmark::ClobberMemory();
  }
  const double macs = MacsPerStep(*model, 3);
  state.counters["MACs/step"] = macs;
  state.counters["GMAC/s"] =
      benchmark::Counter(macs * state.iterations() * 1e-9, benchmark::Counter::kIsRate);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_Step)
    ->Args({0, 0, 1})
    ->Args({0, 0, 0})
    ->Args({10, 0, 1})
    ->Args({0, 1, 1})
    ->ArgNames({"free_hidden", "channels", "noise"});

// Arg 1 (`named`): 0 = the two-gait model, each session at its own gait; 1 = the default recipe's
// three-motion control layer, every session of the batch under one named motion (the server steps
// chunks of 32 sessions, and a game steers its characters by named motion).
// `changing`: every step alternates each session's gait mix by 0.005, as during a ramp.
void RunStepBatch(benchmark::State& state, const std::shared_ptr<const Model>& model, int n,
                  bool named, bool fill_channels, float control_prior = 0,
                  float transition_halflife_s = 0, bool changing = false) {
  std::vector<Generator> generators;
  std::vector<Generator*> pointers;
  std::vector<VectorF> controls, alternate;
  for (int i = 0; i < n; ++i) {
    // The default recipe's generation settings (models/default.recipe), as the server runs them.
    GeneratorOptions options;
    options.seed = i + 1;
    options.feedback_noise = 0;
    options.feedback_sampling = 0.05f;
    options.fill_channels = fill_channels;
    options.control_prior = control_prior;
    options.gibbs_steps = control_prior > 0 ? 1 : options.gibbs_steps;
    options.transition_halflife_s = transition_halflife_s;
    generators.push_back(*Generator::Create(model, options));
    const float gait = static_cast<float>(i % 11) / 10;
    controls.push_back(named ? *ControlPattern(*model, Named(model->controls[1].name))
                             : *ControlPattern(*model, Gait(gait)));
    alternate.push_back(*ControlPattern(*model, Gait(std::min(gait + 0.005f, 1.0f))));
  }
  for (Generator& g : generators) pointers.push_back(&g);
  std::vector<Frame> frames(n);
  BatchStepper stepper;
  for (auto _ : state) {
    if (changing) std::swap(controls, alternate);
    benchmark::DoNotOptimize(stepper.Step(pointers, controls, absl::MakeSpan(frames)));
    benchmark::ClobberMemory();
  }
  const double macs = control_prior > 0 ? MacsPerStep(*model, 1, true) : MacsPerStep(*model, 3);
  state.counters["GMAC/s"] =
      benchmark::Counter(macs * n * state.iterations() * 1e-9, benchmark::Counter::kIsRate);
  state.SetItemsProcessed(state.iterations() * n);  // frames
}

void BM_StepBatch(benchmark::State& state) {
  const bool named = state.range(1) != 0;
  RunStepBatch(state, RandomModel(0, false, named ? 3 : 0), static_cast<int>(state.range(0)), named,
               true);
}
BENCHMARK(BM_StepBatch)
    ->Args({1, 0})
    ->Args({64, 0})
    ->Args({1024, 0})
    ->Args({32, 0})
    ->Args({32, 1})
    ->ArgNames({"sessions", "named"});

// The server's step: a chunk of 32 sessions under one named motion, on the real subject-35
// skeleton with root motion. channels:1 also builds each frame's channel vector (root Euler
// composition and decomposition), as tdbn-experiments and BVH export do; channels:0 is what the
// server runs (GeneratorOptions::fill_channels off: joint angles and the root's path only).
// prior:6 infers the control layer (GeneratorOptions::control_prior 6, one Gibbs step) instead
// of clamping it: B past and W' v on top of the clamped step's products.
void BM_StepBatchSkeleton(benchmark::State& state) {
  RunStepBatch(state, RandomModel(0, true, 3), 32, true, state.range(0) != 0,
               static_cast<float>(state.range(1)));
}
BENCHMARK(BM_StepBatchSkeleton)
    ->Args({1, 0})
    ->Args({0, 0})
    ->Args({0, 6})
    ->ArgNames({"channels", "prior"});

// The transition blend's cost (GeneratorOptions::transition_halflife_s, 0.2 s in the default
// recipe): the server's chunk of 32 sessions on the real skeleton, each under a gait mix that
// either stays (changing:0; the blend then costs a comparison of the control per frame) or
// changes every frame, as during a ramp (changing:1; every frame also decodes what the previous
// control would have given). blend:0 is the raw model under the same controls.
void BM_StepBatchBlend(benchmark::State& state) {
  RunStepBatch(state, RandomModel(0, true, 3), 32, false, false, 0,
               state.range(0) != 0 ? 0.2f : 0.0f, state.range(1) != 0);
}
BENCHMARK(BM_StepBatchBlend)
    ->Args({0, 0})
    ->Args({1, 0})
    ->Args({0, 1})
    ->Args({1, 1})
    ->ArgNames({"blend", "changing"});

// A default-sized dataset: 5,000 frames in 20 clips of 3 labels, 63 correlated features.
data::Dataset DefaultDataset() {
  data::Dataset d;
  d.layout = DefaultLayout();
  const int nf = d.layout.num_features();
  d.normalizer.mean = VectorF::Zero(nf);
  d.normalizer.stddev = VectorF::Ones(nf);
  d.labels = {"walk", "run", "bend"};
  Rng rng(3);
  for (int c = 0; c < 20; ++c) {
    data::Clip clip;
    clip.label_index = c % 3;
    clip.label = d.labels[clip.label_index];
    clip.name = clip.label + std::to_string(c);
    clip.features.resize(250, nf);
    const float period = 44.0f - 8 * clip.label_index;
    for (int t = 0; t < 250; ++t) {
      for (int f = 0; f < nf; ++f) {
        clip.features(t, f) = std::sin(6.2831853f * t / period + 0.4f * f) + 0.1f * rng.Normal();
      }
    }
    d.clips.push_back(std::move(clip));
  }
  return d;
}

void BM_TrainDefault(benchmark::State& state) {
  const data::Dataset dataset = DefaultDataset();
  TrainingConfig config;
  config.part_rbm.epochs = static_cast<int>(state.range(0));
  config.crbm.epochs = static_cast<int>(state.range(0));
  for (auto _ : state) {
    absl::StatusOr<Model> model = TrainTdbn(dataset, config);
    benchmark::DoNotOptimize(model.ok());
  }
  double frames = 0;
  for (const data::Clip& clip : dataset.clips) frames += static_cast<double>(clip.features.rows());
  state.counters["frames"] = frames;
}
BENCHMARK(BM_TrainDefault)->Arg(30)->ArgName("epochs")->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace
}  // namespace tdbn::model

BENCHMARK_MAIN();
