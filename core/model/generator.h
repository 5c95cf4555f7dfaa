// Per-stream generation state: a small copyable object that steps the trained model one frame at a
// time under a control vector that may change between any two frames. Batched stepping for many
// streams is bit-identical to stepping each alone.
#ifndef TDBN_CORE_MODEL_GENERATOR_H_
#define TDBN_CORE_MODEL_GENERATOR_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "core/data/dataset.h"
#include "core/model/model.h"

namespace tdbn::model {

// What the control layer is clamped to: a weighted mix of the model's named controls. Weights need
// not sum to 1. Build one with the helpers below; a model validates it.
struct ControlMix {
  std::vector<std::pair<std::string, float>> weights;  // name -> weight
};
ControlMix Named(std::string name);            // {name: 1}
ControlMix Gait(float g);                       // {first control: 1-g, second control: g}
// The control-layer pattern for `mix`, or INVALID_ARGUMENT naming the unknown control.
absl::StatusOr<VectorF> ControlPattern(const Model& model, const ControlMix& mix);

struct GeneratorOptions {
  uint64_t seed = 1;
  std::string start_clip;      // seed clip name or label; empty = the first clip of the first control
  int start_frame = 0;         // frame within the seed clip (>= order)
  float init_noise = 0;        // σ of Gaussian noise added to the seeded past codes
  float feedback_noise = 0.05f;// σ of Gaussian noise on codes fed back into the past
  int gibbs_steps = 3;
};

struct Frame {
  int64_t index = 0;
  std::vector<float> joint_angles_deg;  // layout.num_joint_channels(), model channel order
  Eigen::Vector3d root_position = Eigen::Vector3d::Zero();  // world, ASF units (zero if paper-exact)
  double root_heading_deg = 0;
  // The skeleton's full canonical channel vector (root translation included), ready for BVH.
  std::vector<double> channels;
};

class Generator {
 public:
  static absl::StatusOr<Generator> Create(std::shared_ptr<const Model> model,
                                          const GeneratorOptions& options);

  // Generates the next frame under `control` (a pattern from ControlPattern).
  absl::Status Step(const VectorF& control, Frame* out);

  // The paper's perturbation: for `duration` frames, the part's codes are replayed from the seed
  // clip `delay` frames behind the current phase instead of being generated.
  absl::Status Perturb(data::BodyPart part, int delay_frames, int duration_frames);

  int64_t frame_index() const;
  const Model& model() const;
  const VectorF& code() const;  // the latest generated code (for analysis)

  // ...implementation-defined state (past codes, RNG, root state, override) follows.
};

// Steps every generator once; `controls[i]` drives `generators[i]`. Uses one matrix product per
// layer for the whole batch; results are bit-identical to calling Step on each.
absl::Status StepBatch(absl::Span<Generator* const> generators, absl::Span<const VectorF> controls,
                       absl::Span<Frame> out);

}  // namespace tdbn::model

#endif  // TDBN_CORE_MODEL_GENERATOR_H_
