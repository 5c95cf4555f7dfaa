#include "core/model/generator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "core/model/kernel.h"
#include "core/model/math.h"
#include "core/model/perturb_limits.h"

namespace tdbn::model {
namespace {

ConstView View(const MatrixF& m) {
  return {m.data(), static_cast<int>(m.rows()), static_cast<int>(m.cols()),
          static_cast<int>(m.rows())};
}

int PartOffset(const Model& model, int part) {
  int offset = 0;
  for (int p = 0; p < part; ++p) offset += static_cast<int>(model.parts[p].c.size());
  return offset;
}

// Adds σ·N(0, 1) to each of the n values, two at a time.
void AddNoise(float sigma, int n, float* values, Rng* rng) {
  for (int i = 0; i + 1 < n; i += 2) {
    float a, b;
    rng->NormalPair(&a, &b);
    values[i] += sigma * a;
    values[i + 1] += sigma * b;
  }
  if (n % 2) {
    float a, b;
    rng->NormalPair(&a, &b);
    values[n - 1] += sigma * a;
  }
}

// visible[:, j] += W hidden[:, j] for the first `columns` columns, skipping W's columns whose unit
// is zero in all of them (AddProductsOfColumns: the same bits as the full product). `active` is
// scratch for the list.
void AddWeightedHidden(const MatrixF& w, const MatrixF& hidden, int columns,
                       std::vector<int>* active, float* visible) {
  const int nh = static_cast<int>(hidden.rows());
  active->clear();
  for (int i = 0; i < nh; ++i) {
    for (int j = 0; j < columns; ++j) {
      if (hidden(i, j) != 0) {
        active->push_back(i);
        break;
      }
    }
  }
  AddProductsOfColumns(View(w), active->data(), static_cast<int>(active->size()), hidden.data(), nh,
                       columns, visible, static_cast<int>(w.rows()));
}

// Hidden units sampled in the Gibbs steps: the free ones, and the control units too when the
// control layer is inferred rather than clamped. They are the last ones of the hidden layer.
int SampledHiddenUnits(const Model& m, const GeneratorOptions& options) {
  return m.crbm.num_free_hidden + (options.control_prior > 0 ? m.crbm.num_control : 0);
}

}  // namespace

ControlMix Named(std::string name) { return {{{std::move(name), 1.0f}}}; }

ControlMix Gait(float g) { return {{{"#0", 1.0f - g}, {"#1", g}}}; }

GeneratorOptions ModelGeneratorOptions(const Model& model) {
  GeneratorOptions options;
  auto get = [&](const char* key, float lo, float hi, float* out) {
    auto it = model.hyper_parameters.find(key);
    float value = 0;
    if (it != model.hyper_parameters.end() && absl::SimpleAtof(it->second, &value) && value >= lo &&
        value <= hi) {
      *out = value;
    }
  };
  get("generation.feedback_noise", 0, 10, &options.feedback_noise);
  get("generation.feedback_sampling", 0, 1, &options.feedback_sampling);
  float gibbs = static_cast<float>(options.gibbs_steps);
  get("generation.gibbs_steps", 1, 1000, &gibbs);
  options.gibbs_steps = static_cast<int>(gibbs);
  get("generation.control_prior", 0, 100, &options.control_prior);
  get("generation.transition_halflife_s", 0, 10, &options.transition_halflife_s);
  return options;
}

absl::StatusOr<VectorF> ControlPattern(const Model& model, const ControlMix& mix) {
  VectorF pattern = VectorF::Zero(model.crbm.num_control);
  for (const auto& [name, weight] : mix.weights) {
    if (!std::isfinite(weight) || std::abs(weight) > 1e3f) {
      return absl::InvalidArgumentError(
          absl::StrCat("control weight for '", name, "' is not a finite number in [-1e3, 1e3]"));
    }
    int index = -1;
    int number = 0;
    if (absl::StartsWith(name, "#") && absl::SimpleAtoi(name.substr(1), &number)) {
      if (number >= 0 && number < static_cast<int>(model.controls.size())) index = number;
    } else {
      for (size_t i = 0; i < model.controls.size(); ++i) {
        if (model.controls[i].name == name) index = static_cast<int>(i);
      }
    }
    if (index < 0) {
      std::string known;
      for (const ControlDef& c : model.controls)
        absl::StrAppend(&known, known.empty() ? "" : ", ", c.name);
      return absl::InvalidArgumentError(
          absl::StrCat("unknown control '", name, "' (the model knows: ", known, ")"));
    }
    if (model.controls[index].pattern.size() != pattern.size()) {
      return absl::FailedPreconditionError("model control pattern has the wrong size");
    }
    pattern += weight * model.controls[index].pattern;
  }
  return pattern;
}

void internal::StepScratch::Resize(const Model& model, int n, int num_sampled_hidden) {
  const CrbmParams& crbm = model.crbm;
  const int nv = model.code_size();
  int max_part = 0;
  for (const auto& index : model.layout.part_features) {
    max_part = std::max(max_part, static_cast<int>(index.size()));
  }
  // Sized by the model's shape, not its address: a stepper may outlive one model and step the
  // next (a reload can put a differently shaped model at the same address).
  const std::array<int, 6> shape = {nv,
                                    crbm.order,
                                    crbm.num_control + crbm.num_free_hidden,
                                    max_part,
                                    model.layout.num_features(),
                                    num_sampled_hidden};
  // Buffers only grow: the batch size changes from step to step (the pacing loop's chunks), and
  // the step uses the first n columns, so a batch no larger than an earlier one allocates nothing.
  if (shape == shape_ && n <= capacity) {
    columns = n;
    return;
  }
  if (shape != shape_) capacity = 0;
  capacity = std::max(capacity, n);
  shape_ = shape;
  const int c = capacity;
  past.resize(crbm.order * nv, c);
  dynamic.resize(nv + num_sampled_hidden, c);
  hidden.resize(crbm.num_control + crbm.num_free_hidden, c);
  visible.resize(nv, c);
  part_out.resize(max_part, c);
  features.resize(model.layout.num_features(), c);
  active_hidden.reserve(hidden.rows());
  old_hidden.resize(hidden.rows(), c);
  old_visible.resize(nv, c);
  old_features.resize(features.rows(), c);
  changed.reserve(c);
  changed_column.assign(c, -1);
  columns = n;
  sampled_hidden = num_sampled_hidden;
}

absl::StatusOr<Generator> Generator::Create(std::shared_ptr<const Model> model,
                                            const GeneratorOptions& options) {
  if (!model) return absl::InvalidArgumentError("generator: no model");
  const Model& m = *model;
  const int nv = m.code_size();
  const int order = m.crbm.order;
  if (nv < 1 || order < 1 || m.crbm.w.rows() != nv || m.crbm.a.cols() != order * nv ||
      m.seed_clips.empty() || m.controls.empty() ||
      m.normalizer.mean.size() != m.layout.num_features()) {
    return absl::FailedPreconditionError("generator: the model is inconsistent (run Validate)");
  }
  if (options.gibbs_steps < 1 || options.gibbs_steps > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("generator: gibbs_steps ", options.gibbs_steps, " not in [1, 1000]"));
  }
  if (!(options.feedback_sampling >= 0 && options.feedback_sampling <= 1)) {
    return absl::InvalidArgumentError("generator: feedback_sampling must be in [0, 1]");
  }
  if (!(options.control_prior >= 0 && options.control_prior <= 100)) {
    return absl::InvalidArgumentError("generator: control_prior must be in [0, 100]");
  }
  if (!(options.transition_halflife_s >= 0 && options.transition_halflife_s <= 10)) {
    return absl::InvalidArgumentError("generator: transition_halflife_s must be in [0, 10]");
  }
  for (float sigma : {options.init_noise, options.feedback_noise}) {
    if (!(sigma >= 0 && sigma <= 10)) {
      return absl::InvalidArgumentError("generator: noise σ must be in [0, 10]");
    }
  }
  if (options.start_frame < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("generator: start_frame ", options.start_frame, " is negative"));
  }
  int clip = -1;
  const std::string& wanted = options.start_clip.empty() ? m.controls[0].name : options.start_clip;
  for (size_t i = 0; i < m.seed_clips.size() && clip < 0; ++i) {
    if (m.seed_clips[i].name == wanted) clip = static_cast<int>(i);
  }
  for (size_t i = 0; i < m.seed_clips.size() && clip < 0; ++i) {
    if (m.seed_clips[i].label == wanted) clip = static_cast<int>(i);
  }
  if (clip < 0) {
    if (!options.start_clip.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("generator: no seed clip named or labelled '", options.start_clip, "'"));
    }
    clip = 0;
  }
  const MatrixF& codes = m.seed_clips[clip].codes;
  const int start = std::max(options.start_frame, order);
  if (start > codes.cols()) {
    return absl::InvalidArgumentError(absl::StrCat("generator: start_frame ", start,
                                                   " is beyond seed clip ", m.seed_clips[clip].name,
                                                   " (", codes.cols(), " frames)"));
  }

  Generator g;
  g.model_ = std::move(model);
  g.options_ = options;
  g.seed_clip_ = clip;
  g.rng_ = Rng(options.seed);
  g.past_.resize(nv, order);
  for (int k = 1; k <= order; ++k) {
    auto column = g.past_.col((order - k) % order);
    column = codes.col(start - k);
    if (options.init_noise > 0) AddNoise(options.init_noise, nv, column.data(), &g.rng_);
  }
  g.head_ = 0;
  g.code_ = codes.col(start - 1);
  // A critically damped spring released at rest from x0 is at x0 (1 + y t) e^(-y t), which is
  // x0 / 2 at y t = 1.67835: so this y makes the offset halve in the half-life. A spring that
  // has all but stopped within one frame (y dt > kMaxDampingPerFrame) is a snap: with a shorter
  // half-life still, y overflows a float and the offset becomes 0 x inf, NaN, for good.
  constexpr double kMaxDampingPerFrame = 50;  // e^-50: nothing of the offset is left
  const double damping = 1.6783469900166608 / options.transition_halflife_s;
  if (options.transition_halflife_s > 0 && options.control_prior == 0 &&
      damping / m.fps <= kMaxDampingPerFrame) {
    g.blend_damping_ = static_cast<float>(damping);
    g.blend_dt_ = static_cast<float>(1 / m.fps);
    g.blend_decay_ = std::exp(-g.blend_damping_ * g.blend_dt_);
    g.blend_offset_.assign(m.layout.num_features(), 0.0f);
    g.blend_rate_.assign(m.layout.num_features(), 0.0f);
  }
  g.scratch_.Resize(m, 1, SampledHiddenUnits(m, options));
  return g;
}

absl::Status Generator::Step(const VectorF& control, Frame* out) {
  if (!out) return absl::InvalidArgumentError("generator: no output frame");
  Generator* self = this;
  return BatchStepper::StepWith(absl::MakeConstSpan(&self, 1), absl::MakeConstSpan(&control, 1),
                                absl::MakeSpan(out, 1), &scratch_);
}

Generator Generator::Snapshot() const {
  Generator copy = *this;
  copy.scratch_ = internal::StepScratch();
  return copy;
}

void Generator::BlendTransition(const float* previous_control_features, float* features) {
  const int size = static_cast<int>(blend_offset_.size());
  float* offset = blend_offset_.data();
  float* rate = blend_rate_.data();
  if (blending_) {
    const float y = blend_damping_, dt = blend_dt_, e = blend_decay_;
    for (int i = 0; i < size; ++i) {
      const float j = rate[i] + offset[i] * y;
      offset[i] = e * (offset[i] + j * dt);
      rate[i] = e * (rate[i] - j * y * dt);
    }
  }
  if (previous_control_features) {
    for (int i = 0; i < size; ++i) offset[i] += previous_control_features[i] - features[i];
    blending_ = true;
  }
  if (!blending_) return;
  float largest = 0;
  for (int i = 0; i < size; ++i) {
    features[i] += offset[i];
    largest = std::max({largest, std::abs(offset[i]), std::abs(rate[i]) * blend_dt_});
  }
  // Far below a thousandth of a degree the offset is noise; dropping it ends the per-frame cost.
  if (largest < 1e-5f) {
    std::fill(blend_offset_.begin(), blend_offset_.end(), 0.0f);
    std::fill(blend_rate_.begin(), blend_rate_.end(), 0.0f);
    blending_ = false;
  }
}

namespace {

// The seed-clip frames f whose replay, starting at f + 1 - delay, stays inside a clip of `frames`
// frames for `duration` frames: [lo, hi], empty when lo > hi.
std::pair<int, int> ReplayMatchRange(int frames, int delay_frames, int duration_frames) {
  return {std::max(delay_frames - 1, 0),
          std::min(frames - 1, frames - duration_frames + delay_frames - 1)};
}

}  // namespace

absl::Status Generator::CheckPerturb(int delay_frames, int duration_frames) const {
  if (delay_frames < kMinPerturbDelayFrames || delay_frames > kMaxPerturbDelayFrames ||
      duration_frames < kMinPerturbDurationFrames || duration_frames > kMaxPerturbDurationFrames) {
    return absl::InvalidArgumentError(absl::StrCat("perturb: delay ", delay_frames, " or duration ",
                                                   duration_frames, " out of range"));
  }
  const Model::SeedClip& clip = model_->seed_clips[seed_clip_];
  const int frames = static_cast<int>(clip.codes.cols());
  const auto [lo, hi] = ReplayMatchRange(frames, delay_frames, duration_frames);
  if (lo > hi) {
    return absl::InvalidArgumentError(absl::StrCat("perturb: seed clip ", clip.name, " (", frames,
                                                   " frames) is too short for delay ", delay_frames,
                                                   " and duration ", duration_frames));
  }
  return absl::OkStatus();
}

absl::Status Generator::Perturb(data::BodyPart part, int delay_frames, int duration_frames) {
  const int p = static_cast<int>(part);
  if (p < 0 || p >= data::kNumBodyParts) return absl::InvalidArgumentError("perturb: bad part");
  if (absl::Status s = CheckPerturb(delay_frames, duration_frames); !s.ok()) return s;
  const Model& m = *model_;
  const MatrixF& codes = m.seed_clips[seed_clip_].codes;
  const int offset = PartOffset(m, p);
  const int size = static_cast<int>(m.parts[p].c.size());
  // The matched frame f is the seed-clip frame in phase with the latest code.
  const auto [lo, hi] =
      ReplayMatchRange(static_cast<int>(codes.cols()), delay_frames, duration_frames);
  int best = lo;
  float best_distance = std::numeric_limits<float>::infinity();
  for (int f = lo; f <= hi; ++f) {
    const float d =
        (codes.col(f).segment(offset, size) - code_.segment(offset, size)).squaredNorm();
    if (d < best_distance) {
      best_distance = d;
      best = f;
    }
  }
  override_part_ = p;
  override_frame_ = best + 1 - delay_frames;
  override_remaining_ = duration_frames;
  return absl::OkStatus();
}

absl::Status BatchStepper::Step(absl::Span<Generator* const> generators,
                                absl::Span<const VectorF> controls, absl::Span<Frame> out) {
  return StepWith(generators, controls, out, &scratch_);
}

absl::Status StepBatch(absl::Span<Generator* const> generators, absl::Span<const VectorF> controls,
                       absl::Span<Frame> out) {
  BatchStepper stepper;
  return stepper.Step(generators, controls, out);
}

absl::Status BatchStepper::StepWith(absl::Span<Generator* const> generators,
                                    absl::Span<const VectorF> controls, absl::Span<Frame> out,
                                    internal::StepScratch* s) {
  const int n = static_cast<int>(generators.size());
  if (controls.size() != generators.size() || out.size() != generators.size()) {
    return absl::InvalidArgumentError(absl::StrCat("step: ", n, " generators but ", controls.size(),
                                                   " controls and ", out.size(), " frames"));
  }
  if (n == 0) return absl::OkStatus();
  for (int j = 0; j < n; ++j) {
    if (!generators[j] || !generators[j]->model_) {
      return absl::InvalidArgumentError(absl::StrCat("step: generator ", j, " is null"));
    }
  }
  const Model& m = *generators[0]->model_;
  const CrbmParams& crbm = m.crbm;
  const int nv = m.code_size(), order = crbm.order, np = order * nv;
  const int nc = crbm.num_control, nf = crbm.num_free_hidden, nh = nc + nf;
  const int gibbs_steps = generators[0]->options_.gibbs_steps;
  const float control_prior = generators[0]->options_.control_prior;
  const int num_sampled = SampledHiddenUnits(m, generators[0]->options_);
  const int first_sampled = nh - num_sampled;
  for (int j = 0; j < n; ++j) {
    if (generators[j]->model_.get() != &m) {
      return absl::InvalidArgumentError("step: a batch must share one Model object");
    }
    if (generators[j]->options_.control_prior != control_prior) {
      return absl::InvalidArgumentError("step: a batch must share control_prior");
    }
    if (num_sampled > 0 && generators[j]->options_.gibbs_steps != gibbs_steps) {
      return absl::InvalidArgumentError("step: a batch must share gibbs_steps");
    }
    if (controls[j].size() != nc || !controls[j].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("step: control ", j, " has ",
                                                     controls[j].size(), " values, expected ", nc,
                                                     " finite values"));
    }
  }
  s->Resize(m, n, num_sampled);

  // Past codes, newest first, one column per stream.
  for (int j = 0; j < n; ++j) {
    const Generator& g = *generators[j];
    for (int k = 1; k <= order; ++k) {
      const int column = (g.head_ - k + order) % order;
      std::copy_n(g.past_.col(column).data(), nv, s->past.col(j).data() + (k - 1) * nv);
    }
  }
  // Dynamic biases: b + A past for the visible units, then c + B past for the sampled hidden units
  // (clamped control units never need theirs).
  const int ld_dynamic = nv + num_sampled;
  for (int j = 0; j < n; ++j) {
    s->dynamic.col(j).head(nv) = crbm.b;
    s->dynamic.col(j).tail(num_sampled) = crbm.c.tail(num_sampled);
  }
  AddProducts(View(crbm.a), s->past.data(), np, n, s->dynamic.data(), ld_dynamic);
  if (num_sampled > 0) {
    AddProducts({crbm.bp.data() + first_sampled, num_sampled, np, nh}, s->past.data(), np, n,
                s->dynamic.data() + nv, ld_dynamic);
  }
  // The request: clamped into the control units, or added to their input as a prior.
  for (int j = 0; j < n; ++j) {
    if (control_prior > 0) {
      float* bias = s->dynamic.col(j).data() + nv;
      for (int i = 0; i < nc; ++i) {
        bias[i] += control_prior * (2 * std::clamp(controls[j](i), 0.0f, 1.0f) - 1);
      }
    } else {
      s->hidden.col(j).head(nc) = controls[j];
    }
  }

  // Hidden units that are zero in every stream of the batch add nothing to the visible layer, so
  // their columns of W are skipped (AddProductsOfColumns: same bits). A named control sets one
  // group of the control units: two thirds of W's products in the default model.
  auto visible_from_hidden = [&] {
    for (int j = 0; j < n; ++j) s->visible.col(j) = s->dynamic.col(j).head(nv);
    AddWeightedHidden(crbm.w, s->hidden, n, &s->active_hidden, s->visible.data());
    SigmoidsInPlace(s->visible.data(), nv * n);
  };
  if (num_sampled == 0) {
    visible_from_hidden();  // a single mean-field step: nothing to alternate with
  } else {
    // Gibbs steps from the latest code: sample the hidden units given the code and the past,
    // then the code's probabilities given them.
    for (int j = 0; j < n; ++j) s->visible.col(j) = s->past.col(j).head(nv);
    for (int step = 0; step < gibbs_steps; ++step) {
      for (int j = 0; j < n; ++j) {
        s->hidden.col(j).segment(first_sampled, num_sampled) = s->dynamic.col(j).tail(num_sampled);
      }
      AddTransposedProducts(
          {crbm.w.data() + static_cast<long>(first_sampled) * nv, nv, num_sampled, nv},
          s->visible.data(), nv, n, s->hidden.data() + first_sampled, nh);
      for (int j = 0; j < n; ++j) {
        float* h = s->hidden.col(j).data() + first_sampled;
        SigmoidsInPlace(h, num_sampled);
        Rng rng = generators[j]->rng_;  // a local copy: see the feedback sampling below
        for (int i = 0; i < num_sampled; ++i) h[i] = rng.Uniform() < h[i] ? 1.0f : 0.0f;
        generators[j]->rng_ = rng;
      }
      visible_from_hidden();
    }
  }

  // Transition blending: for each stream whose clamped control changed, the code its previous
  // control would have given from the same past (and the same sampled free units).
  s->changed.clear();
  for (int j = 0; j < n; ++j) {
    const Generator& g = *generators[j];
    s->changed_column[j] = -1;
    if (g.blend_damping_ > 0 && g.last_control_.size() == nc && g.last_control_ != controls[j]) {
      s->changed_column[j] = static_cast<int>(s->changed.size());
      s->changed.push_back(j);
    }
  }
  const int num_changed = static_cast<int>(s->changed.size());
  if (num_changed > 0) {
    for (int k = 0; k < num_changed; ++k) {
      const int j = s->changed[k];
      s->old_hidden.col(k) = s->hidden.col(j);
      s->old_hidden.col(k).head(nc) = generators[j]->last_control_;
      s->old_visible.col(k) = s->dynamic.col(j).head(nv);
    }
    AddWeightedHidden(crbm.w, s->old_hidden, num_changed, &s->active_hidden, s->old_visible.data());
    SigmoidsInPlace(s->old_visible.data(), nv * num_changed);
  }

  // The new code: mean-field probabilities, one part possibly replayed; fed back with noise.
  for (int j = 0; j < n; ++j) {
    Generator& g = *generators[j];
    auto code = s->visible.col(j);
    int replay_offset = 0, replay_size = 0;
    if (g.override_remaining_ > 0) {
      replay_offset = PartOffset(m, g.override_part_);
      replay_size = static_cast<int>(m.parts[g.override_part_].c.size());
      code.segment(replay_offset, replay_size) = m.seed_clips[g.seed_clip_]
                                                     .codes.col(g.override_frame_)
                                                     .segment(replay_offset, replay_size);
      if (s->changed_column[j] >= 0) {
        s->old_visible.col(s->changed_column[j]).segment(replay_offset, replay_size) =
            code.segment(replay_offset, replay_size);
      }
      ++g.override_frame_;
      if (--g.override_remaining_ == 0) g.override_part_ = -1;
    }
    g.code_ = code;
    auto fed = g.past_.col(g.head_);
    fed = code;
    if (g.options_.feedback_sampling > 0) {
      const float mix = g.options_.feedback_sampling;
      // A local copy keeps the generator's state in registers: through g, every store to `fed`
      // might alias it, so each draw wrote all four words back to memory.
      Rng rng = g.rng_;
      float* values = fed.data();
      for (int i = 0; i < nv; ++i) {
        if (i == replay_offset && replay_size > 0) {
          i += replay_size - 1;
          continue;
        }
        const float p = values[i];
        values[i] = p + mix * ((rng.Uniform() < p ? 1.0f : 0.0f) - p);
      }
      g.rng_ = rng;
    }
    if (g.options_.feedback_noise > 0) {
      const float sigma = g.options_.feedback_noise;
      AddNoise(sigma, replay_offset, fed.data(), &g.rng_);
      AddNoise(sigma, nv - replay_offset - replay_size, fed.data() + replay_offset + replay_size,
               &g.rng_);
    }
    g.head_ = (g.head_ + 1) % order;
  }

  // Decode each part's code (the RBM's expected value or the refit readout), then destandardise.
  const int ld_part = static_cast<int>(s->part_out.rows());
  const int ld_features = static_cast<int>(s->features.rows());
  auto decode = [&](const float* visible, int columns, float* features) {
    for (int p = 0, offset = 0; p < data::kNumBodyParts; ++p) {
      const RbmParams& rbm = m.parts[p];
      const auto& index = m.layout.part_features[p];
      const int rows = static_cast<int>(index.size());
      for (int j = 0; j < columns; ++j) s->part_out.col(j).head(rows) = m.decoder_b(p);
      AddProducts(View(m.decoder_w(p)), visible + offset, nv, columns, s->part_out.data(), ld_part);
      for (int j = 0; j < columns; ++j) {
        for (int i = 0; i < rows; ++i) {
          const int f = index[i];
          features[f + static_cast<long>(j) * ld_features] =
              s->part_out(i, j) * m.normalizer.stddev(f) + m.normalizer.mean(f);
        }
      }
      offset += static_cast<int>(rbm.c.size());
    }
  };
  decode(s->visible.data(), n, s->features.data());
  if (num_changed > 0) decode(s->old_visible.data(), num_changed, s->old_features.data());

  const int num_joints = m.layout.num_joint_channels();
  int num_channels = 0;
  for (const mocap::Bone& bone : m.skeleton.bones)
    num_channels += static_cast<int>(bone.dofs.size());
  for (int j = 0; j < n; ++j) {
    Generator& g = *generators[j];
    Frame& frame = out[j];
    if (g.blend_damping_ > 0) {
      const int k = s->changed_column[j];
      g.BlendTransition(k >= 0 ? s->old_features.col(k).data() : nullptr,
                        s->features.col(j).data());
      g.last_control_ = controls[j];
    }
    frame.index = g.frame_index_++;
    frame.joint_angles_deg.resize(num_joints);
    std::copy_n(s->features.col(j).data(), num_joints, frame.joint_angles_deg.data());
    if (!g.options_.fill_channels) {
      frame.channels.clear();
      data::AdvanceRoot(m.skeleton, m.layout, s->features.col(j).data(), &g.root_);
    } else {
      frame.channels.resize(num_channels);
      if (num_channels > 0) {
        data::FeaturesToChannels(m.skeleton, m.layout, s->features.col(j).data(), &g.root_,
                                 frame.channels.data());
      }
    }
    frame.root_position = g.root_.position;
    frame.root_heading_deg = g.root_.heading_deg;
  }
  return absl::OkStatus();
}

}  // namespace tdbn::model
