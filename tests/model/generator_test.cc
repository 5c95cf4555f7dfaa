// Generator: determinism per seed, batched stepping bit-identical to stepping alone, control
// mixes and switching, the inferred control layer against a direct evaluation, the part-replay
// perturbation, and argument errors.
#include "core/model/generator.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <vector>

#include "core/model/tdbn.h"
#include "tests/model/synthetic.h"

namespace tdbn::model {
namespace {

std::shared_ptr<const Model> TrainedModel(int num_free_hidden, int part_hidden = 10) {
  TrainingConfig config = testing::SmallConfig(30);
  config.num_free_hidden = num_free_hidden;
  config.part_hidden = part_hidden;
  absl::StatusOr<Model> model = TrainTdbn(testing::PeriodicDataset({20, 12}), config);
  EXPECT_TRUE(model.ok()) << model.status();
  return std::make_shared<const Model>(*std::move(model));
}

const std::shared_ptr<const Model>& ControlOnly() {
  static const auto* model = new std::shared_ptr<const Model>(TrainedModel(0));
  return *model;
}
const std::shared_ptr<const Model>& WithFreeHidden() {
  static const auto* model = new std::shared_ptr<const Model>(TrainedModel(6));
  return *model;
}

std::vector<std::vector<float>> Generate(const std::shared_ptr<const Model>& model,
                                         const GeneratorOptions& options, const VectorF& control,
                                         int frames) {
  absl::StatusOr<Generator> g = Generator::Create(model, options);
  EXPECT_TRUE(g.ok()) << g.status();
  std::vector<std::vector<float>> out;
  Frame frame;
  for (int t = 0; t < frames; ++t) {
    EXPECT_TRUE(g->Step(control, &frame).ok());
    EXPECT_EQ(frame.index, t);
    out.push_back(frame.joint_angles_deg);
  }
  return out;
}

bool BitEqual(const std::vector<float>& a, const std::vector<float>& b) {
  // memcmp must not see the null data() of an empty vector, even for no bytes.
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);
}

TEST(GeneratorTest, SameSeedSameFramesDifferentSeedDifferentFrames) {
  for (const auto* model : {&ControlOnly(), &WithFreeHidden()}) {
    const VectorF walk = *ControlPattern(**model, Named("walk"));
    GeneratorOptions options;
    options.seed = 7;
    options.init_noise = 0.1f;
    const auto a = Generate(*model, options, walk, 50);
    const auto b = Generate(*model, options, walk, 50);
    options.seed = 8;
    const auto c = Generate(*model, options, walk, 50);
    ASSERT_EQ(a.size(), 50u);
    EXPECT_EQ(a[0].size(), 20u);
    for (int t = 0; t < 50; ++t) EXPECT_TRUE(BitEqual(a[t], b[t])) << "frame " << t;
    int differing = 0;
    for (int t = 0; t < 50; ++t) differing += !BitEqual(a[t], c[t]);
    EXPECT_GT(differing, 45);
  }
}

TEST(GeneratorTest, NoNoiseIsDeterministicAcrossSeedsWithoutFreeHiddenUnits) {
  // With only control units and no noise, generation is a deterministic mean-field map.
  const VectorF walk = *ControlPattern(*ControlOnly(), Named("walk"));
  GeneratorOptions options;
  options.feedback_noise = 0;
  const auto a = Generate(ControlOnly(), options, walk, 20);
  options.seed = 99;
  const auto b = Generate(ControlOnly(), options, walk, 20);
  for (int t = 0; t < 20; ++t) EXPECT_TRUE(BitEqual(a[t], b[t]));
}

TEST(GeneratorTest, SampledFeedbackIsSeededAndStaysDeterministic) {
  // Partly sampled feedback is the only randomness here (no Gaussian noise, no free units): the
  // same seed repeats the frames, another seed changes them, and λ = 0 is the mean-field map.
  const VectorF walk = *ControlPattern(*ControlOnly(), Named("walk"));
  GeneratorOptions options;
  options.feedback_noise = 0;
  const auto mean_field = Generate(ControlOnly(), options, walk, 30);
  options.feedback_sampling = 0.3f;
  const auto a = Generate(ControlOnly(), options, walk, 30);
  const auto b = Generate(ControlOnly(), options, walk, 30);
  options.seed = 99;
  const auto c = Generate(ControlOnly(), options, walk, 30);
  int differing_seed = 0, differing_mean_field = 0;
  for (int t = 0; t < 30; ++t) {
    EXPECT_TRUE(BitEqual(a[t], b[t])) << "frame " << t;
    differing_seed += !BitEqual(a[t], c[t]);
    differing_mean_field += !BitEqual(a[t], mean_field[t]);
  }
  // Frame 0 is decoded before anything is fed back.
  EXPECT_GT(differing_seed, 25);
  EXPECT_GT(differing_mean_field, 25);
}

TEST(GeneratorTest, FramesAreDecodedWithTheModelsDecoders) {
  // A refit decoder that ignores the code (w = 0, b = 1 for every feature): each joint angle is
  // then exactly mean + stddev, whatever the CRBM generates.
  Model m = *ControlOnly();
  for (int p = 0; p < data::kNumBodyParts; ++p) {
    const auto rows = static_cast<Eigen::Index>(m.layout.part_features[p].size());
    m.decoders[p].w = MatrixF::Zero(rows, m.parts[p].c.size());
    m.decoders[p].b = VectorF::Ones(rows);
  }
  ASSERT_TRUE(m.Validate().ok()) << m.Validate();
  auto model = std::make_shared<const Model>(std::move(m));
  const auto frames =
      Generate(model, GeneratorOptions(), *ControlPattern(*model, Named("walk")), 5);
  for (const auto& frame : frames) {
    for (size_t j = 0; j < frame.size(); ++j) {
      EXPECT_FLOAT_EQ(frame[j], model->normalizer.mean(j) + model->normalizer.stddev(j)) << j;
    }
  }
  // A decoder of the wrong shape does not validate.
  Model bad = *model;
  bad.decoders[2].b = VectorF::Ones(bad.decoders[2].b.size() + 1);
  EXPECT_FALSE(bad.Validate().ok());
}

TEST(GeneratorTest, ModelGeneratorOptionsReadTheRecipesGenerationSettings) {
  Model m = *ControlOnly();
  m.hyper_parameters["generation.feedback_noise"] = "0.125";
  m.hyper_parameters["generation.feedback_sampling"] = "0.05";
  m.hyper_parameters["generation.gibbs_steps"] = "7";
  m.hyper_parameters["generation.control_prior"] = "6";
  m.hyper_parameters["generation.transition_halflife_s"] = "0.25";
  GeneratorOptions o = ModelGeneratorOptions(m);
  EXPECT_EQ(o.feedback_noise, 0.125f);
  EXPECT_EQ(o.feedback_sampling, 0.05f);
  EXPECT_EQ(o.gibbs_steps, 7);
  EXPECT_EQ(o.control_prior, 6.f);
  EXPECT_EQ(o.transition_halflife_s, 0.25f);
  // Unparsable or out-of-range values keep the defaults.
  m.hyper_parameters["generation.feedback_noise"] = "lots";
  m.hyper_parameters["generation.feedback_sampling"] = "1.5";
  m.hyper_parameters["generation.gibbs_steps"] = "0";
  m.hyper_parameters["generation.control_prior"] = "-1";
  m.hyper_parameters["generation.transition_halflife_s"] = "11";
  o = ModelGeneratorOptions(m);
  const GeneratorOptions defaults;
  EXPECT_EQ(o.feedback_noise, defaults.feedback_noise);
  EXPECT_EQ(o.feedback_sampling, defaults.feedback_sampling);
  EXPECT_EQ(o.gibbs_steps, defaults.gibbs_steps);
  EXPECT_EQ(o.control_prior, defaults.control_prior);
  EXPECT_EQ(o.transition_halflife_s, defaults.transition_halflife_s);
}

TEST(GeneratorTest, BatchIsBitIdenticalToSteppingAlone) {
  for (const auto* model : {&ControlOnly(), &WithFreeHidden()}) {
    for (float control_prior : {0.0f, 4.0f}) {
      for (int n : {1, 3, 64}) {
        std::vector<Generator> alone, batched;
        std::vector<VectorF> controls;
        for (int i = 0; i < n; ++i) {
          GeneratorOptions options;
          options.seed = 100 + i;
          options.start_clip = i % 2 ? "run" : "walk";
          options.start_frame = 3 + i % 17;
          options.init_noise = 0.05f * (i % 3);
          options.feedback_sampling = i % 3 == 2 ? 0.5f : 0.0f;
          options.control_prior = control_prior;
          options.transition_halflife_s = i % 2 ? 0.1f : 0.0f;
          alone.push_back(*Generator::Create(*model, options));
          controls.push_back(*ControlPattern(**model, Gait(static_cast<float>(i % 5) / 4)));
          if (i % 4 == 1) {
            ASSERT_TRUE(alone.back().Perturb(data::BodyPart::kLeftLeg, 5, 10).ok());
          }
        }
        batched = alone;
        std::vector<Generator*> pointers;
        for (Generator& g : batched) pointers.push_back(&g);
        std::vector<Frame> batch_frames(n);
        BatchStepper stepper;
        Frame frame;
        for (int t = 0; t < 25; ++t) {
          // Some streams switch, at different frames, some blending the switch and some not.
          for (int i = 0; i < n; i += 3) {
            if (t == 8 + i % 7) controls[i] = *ControlPattern(**model, Gait(1 - controls[i](0)));
          }
          ASSERT_TRUE(stepper.Step(pointers, controls, absl::MakeSpan(batch_frames)).ok());
          for (int i = 0; i < n; ++i) {
            ASSERT_TRUE(alone[i].Step(controls[i], &frame).ok());
            ASSERT_TRUE(BitEqual(frame.joint_angles_deg, batch_frames[i].joint_angles_deg))
                << "n " << n << " stream " << i << " frame " << t << " prior " << control_prior;
            ASSERT_EQ(frame.index, batch_frames[i].index);
            ASSERT_EQ(alone[i].code(), batched[i].code());
          }
        }
      }
    }
  }
}

// One stepper for everything, as the server's step threads keep one: batches of every size and
// of models of other shapes in turn, each step bit-identical to stepping alone. (A stepper sized
// for a smaller model used to write past its buffers: ASan reports it.)
TEST(GeneratorTest, OneStepperStepsBatchesOfAnySizeAndModelsOfAnyShape) {
  static const auto* wide = new std::shared_ptr<const Model>(TrainedModel(0, 20));
  ASSERT_GT((*wide)->code_size(), ControlOnly()->code_size());
  BatchStepper stepper;
  Frame frame;
  for (const auto* model : {&ControlOnly(), wide, &WithFreeHidden(), &ControlOnly(), wide}) {
    std::vector<Generator> alone, batched;
    std::vector<VectorF> controls;
    for (int i = 0; i < 16; ++i) {
      GeneratorOptions options;
      options.seed = 7 + i;
      options.transition_halflife_s = 0.1f;
      alone.push_back(*Generator::Create(*model, options));
      controls.push_back(*ControlPattern(**model, Gait(i % 2)));
    }
    batched = alone;
    std::vector<Generator*> pointers;
    for (Generator& g : batched) pointers.push_back(&g);
    std::vector<Frame> frames(16);
    for (int t = 0; t < 12; ++t) {
      const int n = 1 + (t * 5) % 16;  // 1, 6, 11, 16, 5, ...: grows and shrinks
      ASSERT_TRUE(stepper
                      .Step(absl::MakeConstSpan(pointers).first(n),
                            absl::MakeConstSpan(controls).first(n), absl::MakeSpan(frames).first(n))
                      .ok());
      for (int i = 0; i < n; ++i) {
        ASSERT_TRUE(alone[i].Step(controls[i], &frame).ok());
        ASSERT_TRUE(BitEqual(frame.joint_angles_deg, frames[i].joint_angles_deg))
            << "model " << (*model)->code_size() << " n " << n << " stream " << i;
      }
    }
  }
}

// The step's buffers: sized for the model's shape (not its address), and grown only, so that
// batches no larger than an earlier one reuse them (the pacing loop's chunks change size every
// tick; Eigen allocates through malloc, so this is checked on the buffers themselves).
TEST(GeneratorTest, StepBuffersGrowOnlyAndFollowTheModelsShape) {
  const Model& small = *ControlOnly();
  static const auto* wide = new std::shared_ptr<const Model>(TrainedModel(0, 20));
  const Model& large = **wide;
  internal::StepScratch scratch;
  scratch.Resize(small, 16, 0);
  const float* past = scratch.past.data();
  const float* features = scratch.features.data();
  for (int n : {15, 1, 16, 7}) {
    scratch.Resize(small, n, 0);
    EXPECT_EQ(scratch.columns, n);
    EXPECT_EQ(scratch.past.data(), past) << n;
    EXPECT_EQ(scratch.features.data(), features) << n;
  }
  scratch.Resize(large, 7, 0);
  EXPECT_EQ(scratch.past.rows(), large.crbm.order * large.code_size());
  EXPECT_EQ(scratch.visible.rows(), large.code_size());
  EXPECT_GE(scratch.past.cols(), 7);
  scratch.Resize(small, 7, 0);
  EXPECT_EQ(scratch.past.rows(), small.crbm.order * small.code_size());
  scratch.Resize(small, 7, 3);  // sampled hidden units: the dynamic biases grow
  EXPECT_EQ(scratch.dynamic.rows(), small.code_size() + 3);
}

// A half-life far under a frame is a snap, not a spring so stiff that its offset overflows to
// NaN for good (1e-38 s did so on the frame after a switch).
TEST(GeneratorTest, AHalfLifeFarUnderAFrameIsTheSameAsNone) {
  const auto& model = ControlOnly();
  const VectorF walk = *ControlPattern(*model, Named("walk"));
  const VectorF run = *ControlPattern(*model, Named("run"));
  auto frames = [&](float halflife) {
    GeneratorOptions options;
    options.seed = 4;
    options.transition_halflife_s = halflife;
    options.fill_channels = true;
    Generator g = *Generator::Create(model, options);
    std::vector<std::vector<float>> out;
    Frame frame;
    for (int t = 0; t < 60; ++t) {
      EXPECT_TRUE(g.Step(t < 20 ? walk : run, &frame).ok());
      out.push_back(frame.joint_angles_deg);
      out.emplace_back(frame.channels.begin(), frame.channels.end());
    }
    return out;
  };
  const auto none = frames(0);
  for (float halflife : {1e-39f, 1e-38f, 1e-20f, 1e-4f}) {
    const auto got = frames(halflife);
    for (size_t i = 0; i < got.size(); ++i) {
      ASSERT_TRUE(BitEqual(got[i], none[i])) << halflife << " at " << i / 2;
    }
  }
  // A real half-life still blends: the frame after the switch differs from the raw one.
  EXPECT_FALSE(BitEqual(frames(0.2f)[2 * 20], none[2 * 20]));
}

// A snapshot taken mid-stream (past a switch, during a perturbation and a blend) carries on
// exactly as the original, stepped alone or in a batch.
TEST(GeneratorTest, SnapshotStepsBitForBitAsTheOriginal) {
  const auto& model = ControlOnly();
  GeneratorOptions options;
  options.seed = 9;
  options.feedback_sampling = 0.3f;
  options.transition_halflife_s = 0.2f;
  Generator original = *Generator::Create(model, options);
  const VectorF walk = *ControlPattern(*model, Named("walk"));
  const VectorF run = *ControlPattern(*model, Named("run"));
  Frame frame, again;
  for (int t = 0; t < 12; ++t) ASSERT_TRUE(original.Step(t < 6 ? walk : run, &frame).ok());
  ASSERT_TRUE(original.Perturb(data::BodyPart::kLeftLeg, 4, 8).ok());
  ASSERT_TRUE(original.Step(run, &frame).ok());
  Generator alone = original.Snapshot(), batched = original.Snapshot();
  Generator* pointer = &batched;
  BatchStepper stepper;
  for (int t = 0; t < 30; ++t) {
    const VectorF& control = t % 10 < 5 ? walk : run;
    ASSERT_TRUE(original.Step(control, &frame).ok());
    ASSERT_TRUE(alone.Step(control, &again).ok());
    ASSERT_TRUE(BitEqual(frame.joint_angles_deg, again.joint_angles_deg)) << t;
    ASSERT_TRUE(stepper
                    .Step(absl::MakeConstSpan(&pointer, 1), absl::MakeConstSpan(&control, 1),
                          absl::MakeSpan(&again, 1))
                    .ok());
    ASSERT_TRUE(BitEqual(frame.joint_angles_deg, again.joint_angles_deg)) << t;
    ASSERT_EQ(frame.index, again.index);
  }
}

// One step with an inferred control layer, evaluated directly: each Gibbs step samples every
// control unit from sigmoid(c + B past + W' v + prior (2 p - 1)) with the generator's own random
// numbers, then sets the code to sigmoid(b + A past + W h).
TEST(GeneratorTest, InferredControlLayerSamplesTheCrbmConditional) {
  const auto& model = ControlOnly();
  const CrbmParams& crbm = model->crbm;
  const int nv = model->code_size(), order = crbm.order;
  const MatrixF& codes = model->seed_clips[0].codes;
  int units_on = 0, units_drawn = 0;
  for (float gait : {0.0f, 0.25f, 1.0f}) {
    GeneratorOptions options;
    options.seed = 21;
    options.start_clip = model->seed_clips[0].name;
    options.start_frame = 10;
    options.feedback_noise = 0;
    options.control_prior = 3;
    options.gibbs_steps = 2;
    absl::StatusOr<Generator> g = Generator::Create(model, options);
    ASSERT_TRUE(g.ok()) << g.status();
    const VectorF control = *ControlPattern(*model, Gait(gait));
    Frame frame;
    ASSERT_TRUE(g->Step(control, &frame).ok());

    VectorF past(order * nv);
    for (int k = 1; k <= order; ++k) past.segment((k - 1) * nv, nv) = codes.col(10 - k);
    Rng rng(options.seed);
    VectorF v = codes.col(9), h(crbm.num_control);
    for (int step = 0; step < options.gibbs_steps; ++step) {
      const VectorF input = crbm.c + crbm.bp * past + crbm.w.transpose() * v +
                            options.control_prior * (2 * control.array() - 1).matrix();
      for (int i = 0; i < h.size(); ++i) {
        h(i) = rng.Uniform() < 1 / (1 + std::exp(-input(i))) ? 1.0f : 0.0f;
      }
      units_on += static_cast<int>(h.sum());
      units_drawn += static_cast<int>(h.size());
      v = (crbm.b + crbm.a * past + crbm.w * h).unaryExpr([](float x) {
        return 1 / (1 + std::exp(-x));
      });
    }
    EXPECT_LT((g->code() - v).cwiseAbs().maxCoeff(), 1e-5f) << "gait " << gait;
  }
  // The samples are real draws, not all one way.
  EXPECT_GT(units_on, 0);
  EXPECT_LT(units_on, units_drawn);
}

// A prior far beyond any evidence makes the sampled control layer the requested pattern, so the
// frames are the clamped ones (the same products, bit for bit).
TEST(GeneratorTest, OverwhelmingControlPriorReproducesTheClampedLayer) {
  GeneratorOptions clamped;
  clamped.feedback_noise = 0;
  GeneratorOptions inferred = clamped;
  inferred.control_prior = 100;
  for (const char* name : {"walk", "run"}) {
    const VectorF control = *ControlPattern(*ControlOnly(), Named(name));
    const auto a = Generate(ControlOnly(), clamped, control, 30);
    const auto b = Generate(ControlOnly(), inferred, control, 30);
    for (int t = 0; t < 30; ++t) ASSERT_TRUE(BitEqual(a[t], b[t])) << name << " frame " << t;
  }
}

TEST(GeneratorTest, ControlMixesAndSwitchingChangeTheOutput) {
  const Model& model = *ControlOnly();
  const VectorF walk = *ControlPattern(model, Named("walk"));
  const VectorF run = *ControlPattern(model, Named("run"));
  const VectorF mix = *ControlPattern(model, Gait(0.3f));
  EXPECT_TRUE(mix.isApprox(0.7f * walk + 0.3f * run));
  EXPECT_TRUE(ControlPattern(model, {{{"walk", 0.7f}, {"run", 0.3f}}})->isApprox(mix));
  GeneratorOptions options;
  options.feedback_noise = 0;
  const auto walking = Generate(ControlOnly(), options, walk, 40);
  const auto running = Generate(ControlOnly(), options, run, 40);
  // Same start, different control: the frames part from the first step on.
  double difference = 0;
  for (int t = 0; t < 40; ++t) {
    for (size_t f = 0; f < walking[t].size(); ++f) {
      difference += std::abs(walking[t][f] - running[t][f]);
    }
  }
  EXPECT_GT(difference / (40 * 20), 0.05);
}

// Transition blending against twins stepped without it: the switch frame is the old control's
// frame, the offset then decays like a critically damped spring released at rest (halved at the
// half-life, never overshooting), the codes are never touched, and the blend ends exactly.
TEST(GeneratorTest, TransitionBlendContinuesTheOldPoseAndDecaysToTheRawMotion) {
  auto model = ControlOnly();
  const VectorF walk = *ControlPattern(*model, Named("walk"));
  const VectorF run = *ControlPattern(*model, Named("run"));
  GeneratorOptions options;
  options.feedback_noise = 0;
  Generator raw = *Generator::Create(model, options);
  Generator stays = raw;  // keeps walking: what the old control gives
  options.transition_halflife_s = 0.2f;
  Generator blended = *Generator::Create(model, options);
  Frame r, s, b;
  for (int t = 0; t < 10; ++t) {
    ASSERT_TRUE(raw.Step(walk, &r).ok());
    ASSERT_TRUE(stays.Step(walk, &s).ok());
    ASSERT_TRUE(blended.Step(walk, &b).ok());
    ASSERT_TRUE(BitEqual(b.joint_angles_deg, r.joint_angles_deg)) << "no change, no blend: " << t;
  }
  ASSERT_TRUE(raw.Step(run, &r).ok());
  ASSERT_TRUE(stays.Step(walk, &s).ok());
  ASSERT_TRUE(blended.Step(run, &b).ok());
  const int channels = static_cast<int>(r.joint_angles_deg.size());
  std::vector<float> jump(channels);
  double largest = 0;
  for (int i = 0; i < channels; ++i) {
    EXPECT_NEAR(b.joint_angles_deg[i], s.joint_angles_deg[i], 2e-5) << "switch frame, joint " << i;
    jump[i] = s.joint_angles_deg[i] - r.joint_angles_deg[i];
    largest = std::max(largest, std::abs(double{jump[i]}));
  }
  ASSERT_GT(largest, 0.1) << "the switch must move some joint for this test to mean anything";
  const double y = 1.6783469900166608 / 0.2, dt = 1 / model->fps;
  std::vector<float> previous = jump;
  bool ended = false;
  for (int k = 1; k <= 200; ++k) {
    ASSERT_TRUE(raw.Step(run, &r).ok());
    ASSERT_TRUE(blended.Step(run, &b).ok());
    ASSERT_EQ(raw.code(), blended.code()) << "the blend must not reach the model's codes";
    const double envelope = (1 + y * k * dt) * std::exp(-y * k * dt);
    for (int i = 0; i < channels; ++i) {
      const float offset = b.joint_angles_deg[i] - r.joint_angles_deg[i];
      EXPECT_NEAR(offset, jump[i] * envelope, 2e-5 + 1e-4 * std::abs(jump[i])) << k << " " << i;
      if (std::abs(jump[i]) > 1e-3f) {
        EXPECT_GE(offset * jump[i], 0) << "overshoot at frame " << k << ", joint " << i;
        EXPECT_LE(std::abs(offset), std::abs(previous[i]) + 2e-5f) << k << " " << i;
      }
      previous[i] = offset;
    }
    if (k == std::lround(0.2 * model->fps)) {  // at the half-life
      for (int i = 0; i < channels; ++i) {
        EXPECT_NEAR(previous[i], jump[i] / 2, 2e-5 + 1e-4 * std::abs(jump[i])) << i;
      }
    }
    ended = BitEqual(b.joint_angles_deg, r.joint_angles_deg);
  }
  EXPECT_TRUE(ended) << "after 5 s the blend has ended and the frames are the raw model's";

  // An inferred control layer has no known switch frame: the option changes nothing there.
  options.control_prior = 4;
  options.transition_halflife_s = 0;
  Generator inferred_raw = *Generator::Create(model, options);
  options.transition_halflife_s = 0.2f;
  Generator inferred = *Generator::Create(model, options);
  for (int t = 0; t < 30; ++t) {
    ASSERT_TRUE(inferred_raw.Step(t < 10 ? walk : run, &r).ok());
    ASSERT_TRUE(inferred.Step(t < 10 ? walk : run, &b).ok());
    ASSERT_TRUE(BitEqual(b.joint_angles_deg, r.joint_angles_deg)) << t;
  }
}

TEST(GeneratorTest, PerturbReplaysThePartsRecordedCodes) {
  auto model = ControlOnly();
  GeneratorOptions options;
  options.start_clip = "walk_0";
  options.start_frame = 40;
  absl::StatusOr<Generator> g = Generator::Create(model, options);
  ASSERT_TRUE(g.ok());
  const VectorF walk = *ControlPattern(*model, Named("walk"));
  Frame frame;
  for (int t = 0; t < 5; ++t) ASSERT_TRUE(g->Step(walk, &frame).ok());
  ASSERT_TRUE(g->Perturb(data::BodyPart::kLeftLeg, 10, 6).ok());
  const MatrixF& codes = model->seed_clips[0].codes;
  const int offset = 30, size = 10;  // left leg: after trunk and two arms of 10 units
  std::vector<VectorF> replayed;
  for (int t = 0; t < 7; ++t) {
    ASSERT_TRUE(g->Step(walk, &frame).ok());
    replayed.push_back(g->code().segment(offset, size));
  }
  // Six consecutive recorded frames, then generation again.
  int first = -1;
  for (int f = 0; f < codes.cols(); ++f) {
    if (codes.col(f).segment(offset, size) == replayed[0]) first = f;
  }
  ASSERT_GE(first, 0) << "the first replayed code is a recorded one";
  for (int t = 1; t < 6; ++t) EXPECT_EQ(replayed[t], codes.col(first + t).segment(offset, size));
  EXPECT_NE(replayed[6], codes.col(first + 6).segment(offset, size));
}

// As documented: one part at a time, and a new perturbation ends the running one.
TEST(GeneratorTest, ANewPerturbationEndsTheRunningOne) {
  auto model = ControlOnly();
  GeneratorOptions options;
  options.start_clip = "walk_0";
  options.start_frame = 40;
  Generator g = *Generator::Create(model, options);
  const VectorF walk = *ControlPattern(*model, Named("walk"));
  const MatrixF& codes = model->seed_clips[0].codes;
  auto recorded = [&](int offset) {  // whether the latest code of that part is a recorded one
    for (int f = 0; f < codes.cols(); ++f) {
      if (codes.col(f).segment(offset, 10) == g.code().segment(offset, 10)) return true;
    }
    return false;
  };
  Frame frame;
  ASSERT_TRUE(g.Perturb(data::BodyPart::kLeftLeg, 10, 20).ok());
  for (int t = 0; t < 3; ++t) ASSERT_TRUE(g.Step(walk, &frame).ok());
  EXPECT_TRUE(recorded(30));
  ASSERT_TRUE(g.Perturb(data::BodyPart::kRightArm, 10, 20).ok());
  for (int t = 0; t < 3; ++t) {
    ASSERT_TRUE(g.Step(walk, &frame).ok());
    EXPECT_TRUE(recorded(20)) << t;
    EXPECT_FALSE(recorded(30)) << t;
  }
}

TEST(GeneratorTest, RejectsBadArguments) {
  auto model = ControlOnly();
  EXPECT_EQ(ControlPattern(*model, Named("fly")).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ControlPattern(*model, {{{"walk", std::nanf("")}}}).status().code(),
            absl::StatusCode::kInvalidArgument);
  GeneratorOptions options;
  options.start_clip = "nope";
  EXPECT_EQ(Generator::Create(model, options).status().code(), absl::StatusCode::kInvalidArgument);
  options = {};
  options.start_frame = 100000;
  EXPECT_EQ(Generator::Create(model, options).status().code(), absl::StatusCode::kInvalidArgument);
  options = {};
  options.gibbs_steps = 0;
  EXPECT_EQ(Generator::Create(model, options).status().code(), absl::StatusCode::kInvalidArgument);
  options = {};
  options.feedback_noise = -1;
  EXPECT_EQ(Generator::Create(model, options).status().code(), absl::StatusCode::kInvalidArgument);
  for (float bad : {-0.1f, 1.5f, std::nanf("")}) {
    options = {};
    options.feedback_sampling = bad;
    EXPECT_EQ(Generator::Create(model, options).status().code(),
              absl::StatusCode::kInvalidArgument);
  }
  for (float bad : {-0.5f, 10.5f, std::nanf("")}) {
    options = {};
    options.transition_halflife_s = bad;
    EXPECT_EQ(Generator::Create(model, options).status().code(),
              absl::StatusCode::kInvalidArgument);
  }
  for (float bad : {-1.0f, 101.0f, std::nanf("")}) {
    options = {};
    options.control_prior = bad;
    EXPECT_EQ(Generator::Create(model, options).status().code(),
              absl::StatusCode::kInvalidArgument);
  }
  EXPECT_EQ(Generator::Create(nullptr, {}).status().code(), absl::StatusCode::kInvalidArgument);

  absl::StatusOr<Generator> g = Generator::Create(model, {});
  ASSERT_TRUE(g.ok());
  Frame frame;
  EXPECT_EQ(g->Step(VectorF::Zero(3), &frame).code(), absl::StatusCode::kInvalidArgument);
  VectorF nan = VectorF::Zero(model->crbm.num_control);
  nan(0) = std::nanf("");
  EXPECT_EQ(g->Step(nan, &frame).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(g->frame_index(), 0) << "a rejected step does not advance";
  EXPECT_EQ(g->Perturb(data::BodyPart::kLeftLeg, 0, 100000).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(g->Perturb(data::BodyPart::kLeftLeg, -1, 5).code(), absl::StatusCode::kInvalidArgument);
  // Delay 0 would replay the part in phase: no perturbation at all.
  EXPECT_EQ(g->Perturb(data::BodyPart::kLeftLeg, 0, 5).code(), absl::StatusCode::kInvalidArgument);

  // A batch mixing models is refused.
  absl::StatusOr<Generator> other = Generator::Create(WithFreeHidden(), {});
  ASSERT_TRUE(other.ok());
  std::vector<Generator*> pointers = {&*g, &*other};
  std::vector<VectorF> controls(2, VectorF::Zero(model->crbm.num_control));
  std::vector<Frame> frames(2);
  EXPECT_EQ(StepBatch(pointers, controls, absl::MakeSpan(frames)).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(
      StepBatch(pointers, absl::MakeConstSpan(controls.data(), 1), absl::MakeSpan(frames)).code(),
      absl::StatusCode::kInvalidArgument);
  // So is one mixing clamped and inferred control layers.
  options = {};
  options.control_prior = 2;
  absl::StatusOr<Generator> inferred = Generator::Create(model, options);
  ASSERT_TRUE(inferred.ok());
  pointers = {&*g, &*inferred};
  EXPECT_EQ(StepBatch(pointers, controls, absl::MakeSpan(frames)).code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace tdbn::model
