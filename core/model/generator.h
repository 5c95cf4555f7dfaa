// Per-stream generation state: a small copyable object that steps the trained model one frame at a
// time under a control vector that may change between any two frames. Batched stepping for many
// streams is bit-identical to stepping each alone.
#ifndef TDBN_CORE_MODEL_GENERATOR_H_
#define TDBN_CORE_MODEL_GENERATOR_H_

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "core/data/dataset.h"
#include "core/model/model.h"
#include "core/model/random.h"

namespace tdbn::model {

// What the control layer is clamped to: a weighted mix of the model's named controls. Weights need
// not sum to 1. Build one with the helpers below; a model validates it. A name "#i" stands for
// the model's i-th control.
struct ControlMix {
  std::vector<std::pair<std::string, float>> weights;  // name -> weight
};
ControlMix Named(std::string name);  // {name: 1}
ControlMix Gait(float g);            // {first control ("#0"): 1-g, second control ("#1"): g}
// The control-layer pattern for `mix`, or INVALID_ARGUMENT naming the unknown control.
absl::StatusOr<VectorF> ControlPattern(const Model& model, const ControlMix& mix);

struct GeneratorOptions {
  uint64_t seed = 1;
  std::string start_clip;  // seed clip name or label; empty = the first clip of the first control
  int start_frame = 0;     // first generated position in the seed clip; raised to >= order
  float init_noise = 0;    // σ of Gaussian noise added to the seeded past codes
  float feedback_noise = 0.05f;  // σ of Gaussian noise on codes fed back into the past
  // Fraction λ of a Bernoulli sample in the fed-back code: p + λ (s - p), s ~ Bernoulli(p). 0 =
  // mean-field, 1 = the sampled binary code.
  float feedback_sampling = 0;
  // Gibbs steps per frame; they only matter with free hidden units or an inferred control layer.
  int gibbs_steps = 3;
  // 0 = the control units are clamped to the requested pattern (the paper). > 0 = they are
  // inferred instead: sampled each Gibbs step from the CRBM's conditional p(h | code, past), with
  // control_prior * (2 p - 1) added to each unit's input, p its requested value clipped to [0, 1]
  // (so 0.5 is neutral). A change of control then acts through the model's own inference:
  // transitions come after a random delay and depend on the direction. In [0, 100].
  float control_prior = 0;
  // Transition blending (inertialisation, as game engines blend between animations): half-life in
  // seconds, 0 = off (the model's raw frames). On a frame whose clamped control differs from the
  // previous frame's, the decoded features (joint angles, and root motion where the model has it)
  // are offset by what the previous control would have given minus what the new one gives, so the
  // pose continues where it was; the offset then decays like a critically damped spring released
  // at rest, halving in the half-life. Only the output is blended: the model's codes, and so its
  // dynamics, see the new control at once. No effect with an inferred control layer
  // (control_prior > 0), where a change does not act at a known frame. In [0, 10]; a half-life
  // shorter than 1/30 of a frame would be over within the frame, and is the same as 0.
  float transition_halflife_s = 0;
  // Fill Frame::channels (the skeleton's full channel vector, for BVH). Off, frames carry the
  // joint angles and the root's position and heading only (the same values), and a step skips
  // the root's Euler composition and decomposition: what a server that sends no channels wants.
  bool fill_channels = true;
};

// GeneratorOptions with the model's own generation settings (the recipe's `generation` block,
// stored as hyper-parameters "generation.feedback_noise", ".feedback_sampling", ".gibbs_steps");
// a setting that is missing or out of range keeps the struct's default.
GeneratorOptions ModelGeneratorOptions(const Model& model);

struct Frame {
  int64_t index = 0;
  std::vector<float> joint_angles_deg;  // layout.num_joint_channels(), model channel order
  Eigen::Vector3d root_position =
      Eigen::Vector3d::Zero();  // world, ASF units (zero if paper-exact)
  double root_heading_deg = 0;
  // The skeleton's full canonical channel vector (root translation included), ready for BVH.
  // Empty when the model carries no skeleton or GeneratorOptions::fill_channels is off.
  std::vector<double> channels;
};

namespace internal {
// Working buffers of one step over n streams (columns).
struct StepScratch {
  MatrixF past, dynamic, hidden, visible, part_out, features;
  std::vector<int> active_hidden;  // hidden units non-zero in some stream of the batch
  // Transition blending: the streams whose control changed (their old_* columns, in order), each
  // stream's column in old_* or -1, and the frame their previous control would have given.
  std::vector<int> changed, changed_column;
  MatrixF old_hidden, old_visible, old_features;
  int columns = -1;         // the batch being stepped: the first `columns` columns of each buffer
  int capacity = 0;         // columns allocated
  int sampled_hidden = -1;  // hidden units sampled in the Gibbs steps (rows of `dynamic` past nv)
  std::array<int, 6> shape_ = {};  // the model shape the buffers were sized for
  void Resize(const Model& model, int n, int num_sampled_hidden);
};
}  // namespace internal

class Generator {
 public:
  // `model` must have passed Model::Validate (the trainer and the loader run it).
  static absl::StatusOr<Generator> Create(std::shared_ptr<const Model> model,
                                          const GeneratorOptions& options);

  // Generates the next frame under `control` (a pattern from ControlPattern). `out`'s vectors are
  // resized on first use and reused afterwards.
  absl::Status Step(const VectorF& control, Frame* out);

  // The paper's perturbation: for `duration` frames, the part's codes are replayed from the seed
  // clip `delay` frames behind the current phase instead of being generated. One part is replayed
  // at a time: a new perturbation ends one still running.
  absl::Status Perturb(data::BodyPart part, int delay_frames, int duration_frames);
  // Whether Perturb can take `delay_frames` and `duration_frames` in any state: the ranges, and
  // a seed clip long enough for them (INVALID_ARGUMENT saying which otherwise). Reads only what
  // never changes after Create, so it may run while another thread steps.
  absl::Status CheckPerturb(int delay_frames, int duration_frames) const;

  // A copy of the state alone, without the working buffers for stepping alone (remade by the
  // first Step): for keeping many checkpoints to generate again from. It steps bit for bit as
  // the original would.
  Generator Snapshot() const;

  int64_t frame_index() const { return frame_index_; }
  const Model& model() const { return *model_; }
  const VectorF& code() const { return code_; }  // the latest generated code (for analysis)

 private:
  friend class BatchStepper;
  Generator() = default;
  // Advances the transition offset one frame, adds to it the jump from the previous control's
  // decoded features to `features` (when the control changed; else null), and applies it.
  void BlendTransition(const float* previous_control_features, float* features);

  std::shared_ptr<const Model> model_;
  GeneratorOptions options_;
  int seed_clip_ = 0;
  MatrixF past_;  // code_size x order ring; column head_ receives the next code
  int head_ = 0;
  VectorF code_;
  Rng rng_;
  data::RootState root_;
  int64_t frame_index_ = 0;
  // Active replay of one part's recorded codes (Perturb).
  int override_part_ = -1;
  int override_frame_ = 0;
  int override_remaining_ = 0;
  // Transition blending: the previous frame's control, and the offset added to the decoded
  // features with its rate (per second), decaying by the spring's factors each frame.
  VectorF last_control_;
  std::vector<float> blend_offset_, blend_rate_;
  bool blending_ = false;
  float blend_damping_ = 0, blend_decay_ = 0, blend_dt_ = 0;
  internal::StepScratch scratch_;  // for stepping alone, sized once at Create
};

// Steps many generators of the same Model object with one matrix product per layer for the whole
// batch, reusing its buffers between calls. Results are bit-identical to Generator::Step.
class BatchStepper {
 public:
  absl::Status Step(absl::Span<Generator* const> generators, absl::Span<const VectorF> controls,
                    absl::Span<Frame> out);

 private:
  friend class Generator;
  // The shared implementation: also what Generator::Step runs, with n = 1.
  static absl::Status StepWith(absl::Span<Generator* const> generators,
                               absl::Span<const VectorF> controls, absl::Span<Frame> out,
                               internal::StepScratch* scratch);

  internal::StepScratch scratch_;
};

// Steps every generator once; `controls[i]` drives `generators[i]`. Uses one matrix product per
// layer for the whole batch; results are bit-identical to calling Step on each. Allocates its
// buffers per call: hold a BatchStepper to avoid that.
absl::Status StepBatch(absl::Span<Generator* const> generators, absl::Span<const VectorF> controls,
                       absl::Span<Frame> out);

}  // namespace tdbn::model

#endif  // TDBN_CORE_MODEL_GENERATOR_H_
