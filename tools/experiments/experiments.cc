#include "tools/experiments/experiments.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/analysis/classifier.h"
#include "core/analysis/motion_stats.h"
#include "core/analysis/npss.h"
#include "core/analysis/pca.h"
#include "core/analysis/periodicity.h"
#include "core/analysis/trajectory.h"
#include "core/data/layout.h"
#include "core/data/resample.h"
#include "core/mocap/amc.h"
#include "core/mocap/asf.h"
#include "core/model/generator.h"
#include "tools/experiments/plot.h"

namespace tdbn::experiments {
namespace {

using analysis::NearestCentroid;
using analysis::Pca;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using model::ControlMix;
using model::Generator;
using model::GeneratorOptions;
using model::Model;

// Gait is judged from the legs alone (hip and knee flexion): mean, spread and mean speed over a
// 24-frame window (0.6 s, about one running cycle and half a walking one), centred on the frame.
// So "running" means the legs swing with running amplitude and cadence, not that the arms or trunk
// changed pose the moment the control did.
constexpr int kClassifierWindow = 24;
constexpr int kStayFrames = 20;  // a detected gait must hold this long (0.5 s)

// One generated run: per frame, the decoded joint angles and the generated code.
struct Trace {
  MatrixXd angles;           // frames x joint channels (degrees)
  MatrixXd codes;            // frames x code_size
  std::vector<double> gait;  // the gait parameter per frame, where it applies
};

// What every experiment shares: the model, the projections and the gait classifier.
class Lab {
 public:
  static absl::StatusOr<Lab> Create(std::shared_ptr<const Model> model, const Options& options);

  const Model& model() const { return *model_; }
  const Options& options() const { return options_; }
  int walk_label() const { return walk_; }
  int run_label() const { return run_; }
  int bend_label() const { return bend_; }
  int left_hip() const { return left_hip_; }
  int right_hip() const { return right_hip_; }
  int root_pitch() const { return root_pitch_; }  // the root's rx channel
  const std::vector<std::string>& labels() const { return labels_; }

  absl::StatusOr<model::VectorF> Control(const ControlMix& mix) const {
    return model::ControlPattern(*model_, mix);
  }
  ControlMix GaitMix(double g) const {
    return ControlMix{
        {{labels_[walk_], static_cast<float>(1 - g)}, {labels_[run_], static_cast<float>(g)}}};
  }

  // Runs one generator for `frames` frames; `control_at(t)` gives the mix for frame t;
  // `before_step(t, gen)` may perturb it.
  absl::StatusOr<Trace> Run(
      const GeneratorOptions& options, int frames, const std::function<ControlMix(int)>& control_at,
      const std::function<absl::Status(int, Generator*)>& before_step = nullptr) const;

  GeneratorOptions BaseOptions(uint64_t seed_offset) const {
    GeneratorOptions o = SuiteGeneratorOptions(*model_, options_);
    o.seed = options_.seed * 1000003ULL + seed_offset;
    return o;
  }

  // Joint angles without the root's rotation (heading-relative in root-motion models).
  MatrixXd Body(const MatrixXd& angles) const {
    MatrixXd out(angles.rows(), body_channels_.size());
    for (size_t i = 0; i < body_channels_.size(); ++i) out.col(i) = angles.col(body_channels_[i]);
    return out;
  }
  // Per-frame gait class of a trace (centred windows; ends use the nearest full window).
  std::vector<int> Classify(const MatrixXd& angles) const;
  VectorXd WindowFeature(const MatrixXd& legs, int centre) const;
  // Bone name of body channel i (a column of Body()).
  const std::string& BodyBone(int i) const {
    return model_->skeleton.bones[model_->layout.joint_channels[body_channels_[i]].bone].name;
  }
  // The hip and knee flexion channels the classifier looks at.
  MatrixXd Legs(const MatrixXd& angles) const {
    MatrixXd out(angles.rows(), leg_channels_.size());
    for (size_t i = 0; i < leg_channels_.size(); ++i) out.col(i) = angles.col(leg_channels_[i]);
    return out;
  }

  // The decoded (mean-field) training clips.
  struct DecodedClip {
    std::string name;
    int label = 0;
    MatrixXd angles;
    MatrixXd codes;
  };
  const std::vector<DecodedClip>& clips() const { return clips_; }
  const NearestCentroid& classifier() const { return *classifier_; }
  double classifier_accuracy() const { return classifier_accuracy_; }

  // Real captures read from the data dir: joint angles (model order) at the model's frame rate.
  absl::StatusOr<MatrixXd> LoadReal(const std::string& clip) const;

  std::string Path(const std::string& file) const {
    return (std::filesystem::path(options_.out_dir) / file).string();
  }

 private:
  std::shared_ptr<const Model> model_;
  Options options_;
  std::vector<std::string> labels_;
  int walk_ = -1, run_ = -1, bend_ = -1;
  int left_hip_ = -1, right_hip_ = -1, root_pitch_ = -1;
  std::vector<int> body_channels_;
  std::vector<int> leg_channels_;
  std::vector<DecodedClip> clips_;
  std::optional<NearestCentroid> classifier_;
  double classifier_accuracy_ = 0;
};

// Decodes codes (code_size x frames) to joint angles (frames x joints) with the model's decoders.
MatrixXd Decode(const Model& m, const model::MatrixF& codes) {
  const int joints = m.layout.num_joint_channels();
  MatrixXd out(codes.cols(), joints);
  Eigen::VectorXf features(m.layout.num_features());
  for (Eigen::Index t = 0; t < codes.cols(); ++t) {
    int offset = 0;
    for (int p = 0; p < data::kNumBodyParts; ++p) {
      const model::MatrixF& w = m.decoder_w(p);
      const Eigen::VectorXf v = w * codes.col(t).segment(offset, w.cols()) + m.decoder_b(p);
      const std::vector<int>& idx = m.layout.part_features[p];
      for (size_t i = 0; i < idx.size(); ++i) features(idx[i]) = v(i);
      offset += static_cast<int>(w.cols());
    }
    for (int j = 0; j < joints; ++j) {
      out(t, j) = m.normalizer.mean(j) + m.normalizer.stddev(j) * features(j);
    }
  }
  return out;
}

absl::StatusOr<Lab> Lab::Create(std::shared_ptr<const Model> model, const Options& options) {
  Lab lab;
  lab.model_ = model;
  lab.options_ = options;
  for (const model::ControlDef& c : model->controls) lab.labels_.push_back(c.name);
  auto find = [&](const std::string& name) {
    auto it = std::find(lab.labels_.begin(), lab.labels_.end(), name);
    return it == lab.labels_.end() ? -1 : static_cast<int>(it - lab.labels_.begin());
  };
  lab.walk_ = find("walk");
  lab.run_ = find("run");
  lab.bend_ = find("bend");
  if (lab.walk_ < 0 || lab.run_ < 0) {
    return absl::FailedPreconditionError(
        "the experiments need a model with 'walk' and 'run' controls");
  }
  const mocap::Skeleton& sk = model->skeleton;
  for (int j = 0; j < model->layout.num_joint_channels(); ++j) {
    const mocap::Channel& ch = model->layout.joint_channels[j];
    if (ch.bone != 0) lab.body_channels_.push_back(j);
    if (ch.bone == 0 && ch.dof == mocap::Dof::kRx) lab.root_pitch_ = j;
    const std::string& bone = sk.bones[ch.bone].name;
    if (ch.dof == mocap::Dof::kRx && bone == "lfemur") lab.left_hip_ = j;
    if (ch.dof == mocap::Dof::kRx && bone == "rfemur") lab.right_hip_ = j;
    if (ch.dof == mocap::Dof::kRx &&
        (bone == "lfemur" || bone == "rfemur" || bone == "ltibia" || bone == "rtibia")) {
      lab.leg_channels_.push_back(j);
    }
  }
  if (lab.left_hip_ < 0 || lab.right_hip_ < 0 || lab.leg_channels_.size() != 4 ||
      lab.root_pitch_ < 0) {
    return absl::FailedPreconditionError(
        "model lacks the root/lfemur/rfemur/ltibia/rtibia rx channels");
  }
  // Classifier: window features of the decoded training clips, labelled by their control.
  std::vector<VectorXd> rows;
  std::vector<int> labels;
  for (const Model::SeedClip& clip : model->seed_clips) {
    const int label = find(clip.label);
    if (label < 0) continue;
    DecodedClip d{clip.name, label, Decode(*model, clip.codes),
                  clip.codes.cast<double>().transpose()};
    const MatrixXd legs = lab.Legs(d.angles);
    for (int t = kClassifierWindow / 2; t + kClassifierWindow / 2 <= legs.rows(); t += 2) {
      rows.push_back(lab.WindowFeature(legs, t));
      labels.push_back(label);
    }
    lab.clips_.push_back(std::move(d));
  }
  if (rows.empty()) return absl::FailedPreconditionError("model has no labelled seed clips");
  MatrixXd x(rows.size(), rows[0].size());
  for (size_t i = 0; i < rows.size(); ++i) x.row(i) = rows[i].transpose();
  auto classifier = NearestCentroid::Fit(x, labels, static_cast<int>(lab.labels_.size()));
  if (!classifier.ok()) return classifier.status();
  lab.classifier_ = std::move(*classifier);
  lab.classifier_accuracy_ = lab.classifier_->Accuracy(x, labels);
  return lab;
}

VectorXd Lab::WindowFeature(const MatrixXd& legs, int centre) const {
  const int n = static_cast<int>(legs.rows());
  const int w = std::min(kClassifierWindow, n);
  const int start = std::clamp(centre - kClassifierWindow / 2, 0, n - w);
  const MatrixXd win = legs.middleRows(start, w);
  const VectorXd mean = win.colwise().mean().transpose();
  const VectorXd sd =
      ((win.rowwise() - mean.transpose()).array().square().colwise().mean()).sqrt().transpose();
  // Mean speed (degrees per frame): with the spread, it tells cadence from amplitude.
  VectorXd speed = VectorXd::Zero(mean.size());
  if (w > 1) {
    speed = (win.bottomRows(w - 1) - win.topRows(w - 1)).cwiseAbs().colwise().mean().transpose();
  }
  VectorXd f(3 * mean.size());
  f << mean, sd, speed;
  return f;
}

std::vector<int> Lab::Classify(const MatrixXd& angles) const {
  const MatrixXd legs = Legs(angles);
  std::vector<int> out(legs.rows());
  for (int t = 0; t < legs.rows(); ++t) out[t] = classifier_->Classify(WindowFeature(legs, t));
  return out;
}

absl::StatusOr<Trace> Lab::Run(
    const GeneratorOptions& options, int frames, const std::function<ControlMix(int)>& control_at,
    const std::function<absl::Status(int, Generator*)>& before_step) const {
  auto gen = Generator::Create(model_, options);
  if (!gen.ok()) return gen.status();
  Trace trace;
  trace.angles.resize(frames, model_->layout.num_joint_channels());
  trace.codes.resize(frames, model_->code_size());
  model::Frame frame;
  for (int t = 0; t < frames; ++t) {
    if (before_step) {
      if (auto s = before_step(t, &*gen); !s.ok()) return s;
    }
    auto control = Control(control_at(t));
    if (!control.ok()) return control.status();
    if (auto s = gen->Step(*control, &frame); !s.ok()) return s;
    for (int j = 0; j < trace.angles.cols(); ++j) trace.angles(t, j) = frame.joint_angles_deg[j];
    trace.codes.row(t) = gen->code().cast<double>().transpose();
  }
  return trace;
}

absl::StatusOr<MatrixXd> Lab::LoadReal(const std::string& clip) const {
  // Subjects 02 and 16 ship without an ASF; CMU's dof layout is the same for all, so 35.asf reads
  // them (data/cmu/README.md).
  const std::string subject = clip.substr(0, clip.find('_'));
  std::string asf = (std::filesystem::path(options_.data_dir) / (subject + ".asf")).string();
  if (!std::filesystem::exists(asf)) {
    asf = (std::filesystem::path(options_.data_dir) / "35.asf").string();
  }
  auto skeleton = mocap::ReadAsfFile(asf);
  if (!skeleton.ok()) return skeleton.status();
  auto motion = mocap::ReadAmcFile(
      (std::filesystem::path(options_.data_dir) / (clip + ".amc")).string(), *skeleton);
  if (!motion.ok()) return motion.status();
  // Map the model's joint channels (bone name, dof) to this skeleton's canonical channels.
  const std::vector<mocap::Channel> channels = skeleton->Channels();
  std::vector<int> index;
  for (const mocap::Channel& ch : model_->layout.joint_channels) {
    const int bone = skeleton->FindBone(model_->skeleton.bones[ch.bone].name);
    auto it = std::find(channels.begin(), channels.end(), mocap::Channel{bone, ch.dof});
    if (bone < 0 || it == channels.end()) {
      return absl::FailedPreconditionError(absl::StrCat(clip, ": skeleton lacks a model channel"));
    }
    index.push_back(static_cast<int>(it - channels.begin()));
  }
  // To the model's rate as the training data was: unwrapped angles (no +-180 wraps), anti-aliased
  // and decimated.
  auto resampled = data::Resample(*skeleton, *motion, model_->fps);
  if (!resampled.ok()) return resampled.status();
  MatrixXd out(resampled->num_frames(), index.size());
  for (int t = 0; t < resampled->num_frames(); ++t) {
    for (size_t j = 0; j < index.size(); ++j) out(t, j) = resampled->frames(t, index[j]);
  }
  return out;
}

// ---- helpers -----------------------------------------------------------------------------------

MatrixXd Stack(const std::vector<MatrixXd>& parts) {
  Eigen::Index rows = 0;
  for (const MatrixXd& p : parts) rows += p.rows();
  MatrixXd out(rows, parts.empty() ? 0 : parts[0].cols());
  Eigen::Index r = 0;
  for (const MatrixXd& p : parts) {
    out.middleRows(r, p.rows()) = p;
    r += p.rows();
  }
  return out;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - lo) * (v[hi] - v[lo]);
}

// First frame in [from, to) after which `labels` equal `label` for kStayFrames frames (or to the
// end of the trace); -1 if none.
int FirstSettled(const std::vector<int>& labels, int label, int from, int to) {
  for (int t = std::max(0, from); t < to; ++t) {
    const int end = std::min<int>(t + kStayFrames, labels.size());
    bool all = end > t;
    for (int u = t; u < end && all; ++u) all = labels[u] == label;
    if (all) return t;
  }
  return -1;
}

MatrixXd TimeSeries(const VectorXd& y, int first_frame = 0) {
  MatrixXd out(y.size(), 2);
  for (Eigen::Index t = 0; t < y.size(); ++t) out.row(t) << first_frame + t, y(t);
  return out;
}

// Renders the check's picture (`more` = false) or one more picture of the same experiment.
void Render(const Lab& lab, const Plot& plot, const std::string& stem, CheckResult* check,
            bool more = false) {
  auto s = RenderPlot(plot, lab.options().out_dir, stem, lab.options().terminal);
  if (!s.ok()) {
    check->details.push_back({"picture_failed", 1});
    absl::FPrintF(stderr, "warning: %s\n", s.ToString());
    return;
  }
  std::string file = lab.options().terminal.empty() ? stem + ".gp" : stem + ".png";
  if (more) {
    check->more_pictures.push_back(std::move(file));
  } else {
    check->picture = std::move(file);
  }
}

CheckResult Failed(CheckResult c, const absl::Status& status) {
  c.error = status.ToString();
  Judge(&c);
  return c;
}

// The walking period from a long unperturbed walk's left hip, and that walk.
struct ReferenceWalk {
  Trace trace;
  double period = 0;
  int settle = 80;
};

absl::StatusOr<ReferenceWalk> MakeReferenceWalk(const Lab& lab) {
  ReferenceWalk ref;
  GeneratorOptions o = lab.BaseOptions(1);
  o.start_clip = "walk";
  const int frames = lab.options().quick ? 320 : 480;
  auto trace = lab.Run(o, frames, [&](int) { return lab.GaitMix(0); });
  if (!trace.ok()) return trace.status();
  ref.trace = std::move(*trace);
  const VectorXd hip = ref.trace.angles.col(lab.left_hip()).tail(frames - ref.settle);
  auto period = analysis::DominantPeriod(hip, 15, 100);
  if (!period.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat("generated walk has no rhythm: ", period.status().ToString()));
  }
  ref.period = period->period;
  return ref;
}

// ---- 1. limit cycle ----------------------------------------------------------------------------

CheckResult LimitCycle(const Lab& lab, const ReferenceWalk& ref) {
  CheckResult c;
  c.name = "1_limit_cycle";
  c.measure = "fraction of noisy-start walks that end on the loop";
  c.comparison = ">=";
  c.threshold = 0.9;
  std::vector<MatrixXd> walk_codes;
  for (const auto& clip : lab.clips()) {
    if (clip.label == lab.walk_label()) walk_codes.push_back(clip.codes);
  }
  auto pca = analysis::FitPca(Stack(walk_codes), 2);
  if (!pca.ok()) return Failed(c, pca.status());
  const MatrixXd ref_path =
      pca->Project(ref.trace.codes.bottomRows(ref.trace.codes.rows() - ref.settle));
  auto loop = analysis::AverageCycle(ref_path, ref.period, 64);
  if (!loop.ok()) return Failed(c, loop.status());
  const double diameter = analysis::Diameter(*loop);
  const double tolerance = 0.15 * diameter;
  const int walks = lab.options().quick ? 30 : 100;
  const int frames = 200, settle = 80;  // 5 s walks, judged after 2 s
  const float init_noise = 0.3f;
  std::vector<MatrixXd> paths, starts, ends;
  int on_loop = 0;
  std::vector<double> start_distance, end_distance;
  for (int i = 0; i < walks; ++i) {
    GeneratorOptions o = lab.BaseOptions(100 + i);
    o.start_clip = "walk";
    o.start_frame = 3 + (i * 7) % 40;
    o.init_noise = init_noise;
    auto trace = lab.Run(o, frames, [&](int) { return lab.GaitMix(0); });
    if (!trace.ok()) return Failed(c, trace.status());
    const MatrixXd path = pca->Project(trace->codes);
    std::vector<double> d;
    for (int t = settle; t < frames; ++t) {
      d.push_back(analysis::DistanceToClosedPolyline(path.row(t).transpose(), *loop));
    }
    const double d90 = Percentile(d, 0.9);
    end_distance.push_back(d90);
    start_distance.push_back(analysis::DistanceToClosedPolyline(path.row(0).transpose(), *loop));
    on_loop += d90 <= tolerance;
    paths.push_back(path);
    starts.push_back(path.topRows(1));
    ends.push_back(path.bottomRows(1));
  }
  // The noise floor: the reference walk's own distance to its mean cycle.
  std::vector<double> ref_d;
  for (Eigen::Index t = 0; t < ref_path.rows(); ++t) {
    ref_d.push_back(analysis::DistanceToClosedPolyline(ref_path.row(t).transpose(), *loop));
  }
  c.value = static_cast<double>(on_loop) / walks;
  c.details = {{"walks", double(walks)},
               {"init_noise_sigma", init_noise},
               {"walking_period_frames", ref.period},
               {"loop_diameter_pca", diameter},
               {"tolerance_pca", tolerance},
               {"median_start_distance", Percentile(start_distance, 0.5)},
               {"median_end_distance_p90", Percentile(end_distance, 0.5)},
               {"worst_end_distance_p90", Percentile(end_distance, 1.0)},
               {"reference_walk_distance_p90", Percentile(ref_d, 0.9)}};
  Judge(&c);
  Plot plot;
  plot.title = absl::StrFormat("Limit cycle: %d walks from noisy starts (%.0f%% end on the loop)",
                               walks, 100 * c.value);
  plot.xlabel = "PC1 (walking codes)";
  plot.ylabel = "PC2";
  plot.series.push_back(Lines("trajectories", paths, "#9ecae1", 0.8));
  MatrixXd closed(loop->rows() + 1, 2);
  closed << *loop, loop->topRows(1);
  plot.series.push_back(Lines("reference walking loop", {closed}, "#000000", 3));
  plot.series.push_back(Points("starts", {Stack(starts)}, "#2ca02c", 0.9));
  plot.series.push_back(Points("ends", {Stack(ends)}, "#d62728", 0.9));
  Render(lab, plot, "1_limit_cycle", &c);
  return c;
}

// ---- 2. leg synchronisation --------------------------------------------------------------------

CheckResult LegSync(const Lab& lab, const ReferenceWalk& ref) {
  CheckResult c;
  c.name = "2_leg_sync";
  c.measure = "phase error after re-lock (cycles, 0..0.5)";
  c.comparison = "<=";
  c.threshold = 0.1;
  const int perturb_at = 100, duration = 20;
  const int delay = static_cast<int>(std::lround(ref.period / 2));
  const int frames = lab.options().quick ? 320 : 440;
  GeneratorOptions o = lab.BaseOptions(7);
  o.start_clip = "walk";
  auto trace = lab.Run(
      o, frames, [&](int) { return lab.GaitMix(0); },
      [&](int t, Generator* g) {
        return t == perturb_at ? g->Perturb(data::BodyPart::kLeftLeg, delay, duration)
                               : absl::OkStatus();
      });
  if (!trace.ok()) return Failed(c, trace.status());
  // The same walk without the perturbation (same seed), to see which leg's phase moved.
  auto twin = lab.Run(o, frames, [&](int) { return lab.GaitMix(0); });
  if (!twin.ok()) return Failed(c, twin.status());
  const VectorXd left = trace->angles.col(lab.left_hip());
  const VectorXd right = trace->angles.col(lab.right_hip());
  const VectorXd twin_left = twin->angles.col(lab.left_hip());
  const VectorXd twin_right = twin->angles.col(lab.right_hip());
  const double p = ref.period;
  const int w = static_cast<int>(std::ceil(p)) + 4;  // one cycle and a little
  auto lag = [&](const VectorXd& a, const VectorXd& b, int start, int len) {
    return analysis::PhaseDifference(a.segment(start, len), b.segment(start, len), p);
  };
  auto phase = [&](int start, int len) { return lag(left, right, start, len); };
  const int before_start = std::max(3, perturb_at - 2 * w);
  auto before = phase(before_start, perturb_at - before_start);
  auto during = phase(perturb_at, w);
  auto after = phase(frames - 2 * w, 2 * w);
  // How far each leg is from its unperturbed twin: right after the replay, and at the end.
  const int replay_end = perturb_at + duration;
  auto left_shift = lag(twin_left, left, replay_end, w);
  auto left_shift_end = lag(twin_left, left, frames - 2 * w, 2 * w);
  auto right_shift_end = lag(twin_right, right, frames - 2 * w, 2 * w);
  for (const auto* r : {&before, &during, &after, &left_shift, &left_shift_end, &right_shift_end}) {
    if (!r->ok()) return Failed(c, r->status());
  }
  c.value = analysis::CircularDistance(*after, *before);
  const double shift = analysis::CircularDistance(*during, *before);
  const double left_moved = analysis::CircularDistance(*left_shift, 0);
  // How many frames after the replay the phase is back within tolerance (sliding cycle window).
  int relock = -1;
  for (int s = replay_end; s + w <= frames; ++s) {
    auto ph = phase(s, w);
    if (ph.ok() && analysis::CircularDistance(*ph, *before) <= c.threshold) {
      relock = s + w - replay_end;
      break;
    }
  }
  c.details = {{"walking_period_frames", p},
               {"delay_frames", double(delay)},
               {"duration_frames", double(duration)},
               {"phase_before", *before},
               {"phase_during_perturbation", *during},
               {"phase_last_cycles", *after},
               {"relative_shift_in_first_cycle", shift},
               {"left_shift_vs_twin_after_replay", *left_shift},
               {"left_shift_vs_twin_at_end", *left_shift_end},
               {"right_shift_vs_twin_at_end", *right_shift_end},
               {"frames_to_relock", double(relock)}};
  // The check is only meaningful if the replay moved the left leg's phase (the paper's Fig. 5:
  // "the green line shifted its phase at frame 100"). Against the unperturbed twin, not against
  // the right leg: the right leg may follow within the same cycle, which hides the shift from
  // the legs' relative phase.
  c.conditions.push_back(
      {"the replay shifted the left leg's phase by >= 0.1 cycle (vs an unperturbed twin)",
       left_moved >= 0.1});
  Judge(&c);
  Plot plot;
  plot.title = absl::StrFormat(
      "Leg synchronisation: left leg replayed %d frames late at frame %d (left moved %.2f cycle; "
      "legs' phase %.2f -> %.2f)",
      delay, perturb_at, left_moved, *before, *after);
  plot.xlabel = "frame (40 fps)";
  plot.ylabel = "hip flexion femur.rx (degrees)";
  plot.series.push_back(Lines("left hip", {TimeSeries(left)}, "#2ca02c", 2));
  plot.series.push_back(Lines("right hip", {TimeSeries(right)}, "#1f77b4", 2));
  plot.vertical_marks = {double(perturb_at), double(perturb_at + duration)};
  plot.mark_labels = {"perturbation", "end"};
  Render(lab, plot, "2_leg_sync", &c);
  return c;
}

// ---- 3. gait transition ------------------------------------------------------------------------

// Per body channel, the 99.9th percentile of |frame-to-frame change| in the real walk and run
// captures, resampled as for training (unwrapped, anti-aliased, 40 fps). A percentile, not the
// maximum: the captures hold single-frame marker glitches (lthumb and rhand flip by ~175 deg),
// which would make any jump look small. Falls back to the decoded training clips.
Eigen::VectorXd TrainingJumpReference(const Lab& lab, std::string* source) {
  std::vector<std::vector<double>> steps;
  auto add = [&](const MatrixXd& body) {
    steps.resize(body.cols());
    for (Eigen::Index t = 1; t < body.rows(); ++t) {
      for (Eigen::Index j = 0; j < body.cols(); ++j) {
        steps[j].push_back(std::abs(body(t, j) - body(t - 1, j)));
      }
    }
  };
  *source = "real training captures";
  for (const auto& clip : lab.clips()) {
    if (clip.label != lab.walk_label() && clip.label != lab.run_label()) continue;
    auto real = lab.LoadReal(clip.name);
    if (real.ok()) add(lab.Body(*real));
  }
  if (steps.empty()) {
    *source = "decoded training clips";
    for (const auto& clip : lab.clips()) add(lab.Body(clip.angles));
  }
  Eigen::VectorXd out(steps.size());
  for (size_t j = 0; j < steps.size(); ++j) out(j) = std::max(Percentile(steps[j], 0.999), 1e-3);
  return out;
}

CheckResult GaitTransition(const Lab& lab, const Eigen::VectorXd& training_jump) {
  CheckResult c;
  c.name = "3_gait_transition";
  c.measure = "frames from gait 0->1 until classified running";
  c.comparison = "<=";
  c.threshold = 20;
  const int switch_at = 120, frames = 300;
  GeneratorOptions o = lab.BaseOptions(11);
  o.start_clip = "walk";
  const auto abrupt_switch = [&](int t) { return lab.GaitMix(t < switch_at ? 0 : 1); };
  auto trace = lab.Run(o, frames, abrupt_switch);
  if (!trace.ok()) return Failed(c, trace.status());
  const std::vector<int> labels = lab.Classify(trace->angles);
  const int detected = FirstSettled(labels, lab.run_label(), switch_at, frames - kStayFrames);
  // Walking just before the switch (windows that do not reach past it), so latency is real.
  const int walk_check = switch_at - kStayFrames - kClassifierWindow / 2;
  const int walking_before =
      FirstSettled(labels, lab.walk_label(), walk_check, walk_check + 1) == walk_check;
  c.value = detected < 0 ? std::numeric_limits<double>::infinity() : detected - switch_at;
  const MatrixXd body = lab.Body(trace->angles);
  // Worst channel: generated jump around the switch relative to that channel's real reference.
  const VectorXd jumps = analysis::MaxFrameJumpPerChannel(body.middleRows(switch_at - 20, 100));
  Eigen::Index worst = 0;
  const double ratio = (jumps.array() / training_jump.array()).maxCoeff(&worst);
  const double jump = jumps(worst);
  // The same without the hands (hand, fingers, thumb), whose captures hold marker flips.
  double ratio_without_hands = 0;
  for (Eigen::Index j = 0; j < jumps.size(); ++j) {
    if (data::IsHandBone(lab.BodyBone(static_cast<int>(j)))) continue;
    ratio_without_hands = std::max(ratio_without_hands, jumps(j) / training_jump(j));
  }
  int worst_frame = switch_at - 20;
  {
    const VectorXd track = body.col(worst).segment(switch_at - 20, 100);
    double biggest = -1;
    for (Eigen::Index t = 1; t < track.size(); ++t) {
      if (std::abs(track(t) - track(t - 1)) > biggest) {
        biggest = std::abs(track(t) - track(t - 1));
        worst_frame = switch_at - 20 + static_cast<int>(t);
      }
    }
  }
  const double steady_jump = analysis::MaxFrameJumpPerChannel(body.topRows(switch_at - 20))(worst);
  absl::FPrintF(stderr,
                "3_gait_transition: worst jump on %s (%.1f deg at frame %d; real p99.9 %.1f deg; "
                "%.1f deg before the window, walking)\n",
                lab.BodyBone(static_cast<int>(worst)), jump, worst_frame, training_jump(worst),
                steady_jump);
  // The model's own frames, without the transition blend: the same codes (the blend never
  // reaches them), so this is what the blend hides. Reported, not judged.
  double raw_ratio = ratio, raw_jump = jump;
  Eigen::Index raw_worst = worst;
  std::optional<Trace> raw;
  if (o.transition_halflife_s > 0 && o.control_prior == 0) {
    GeneratorOptions unblended = o;
    unblended.transition_halflife_s = 0;
    auto r = lab.Run(unblended, frames, abrupt_switch);
    if (!r.ok()) return Failed(c, r.status());
    const VectorXd raw_jumps =
        analysis::MaxFrameJumpPerChannel(lab.Body(r->angles).middleRows(switch_at - 20, 100));
    raw_ratio = (raw_jumps.array() / training_jump.array()).maxCoeff(&raw_worst);
    raw_jump = raw_jumps(raw_worst);
    absl::FPrintF(stderr,
                  "3_gait_transition: without the %.2f s transition blend: worst jump on %s "
                  "(%.1f deg)\n",
                  o.transition_halflife_s, lab.BodyBone(static_cast<int>(raw_worst)), raw_jump);
    raw = *std::move(r);
  }
  auto run_period = analysis::DominantPeriod(
      trace->angles.col(lab.left_hip()).tail(frames - switch_at - 40), 10, 60);
  c.details = {{"switch_frame", double(switch_at)},
               {"classified_running_at", double(detected)},
               {"max_joint_jump_deg", jump},
               {"worst_channel_reference_jump_deg", training_jump(worst)},
               {"worst_channel", double(worst)},
               {"largest_jump_any_channel_deg", jumps.maxCoeff()},
               {"jump_ratio", ratio},
               {"jump_ratio_without_hands", ratio_without_hands},
               {"worst_jump_frame", double(worst_frame)},
               {"worst_channel_jump_while_walking_deg", steady_jump},
               {"running_period_frames", run_period.ok() ? run_period->period : NAN},
               {"transition_halflife_s", o.control_prior == 0 ? o.transition_halflife_s : 0},
               {"unblended_max_joint_jump_deg", raw_jump},
               {"unblended_worst_channel", double(raw_worst)},
               {"unblended_jump_ratio", raw_ratio}};
  c.conditions.push_back({"walking before the switch", walking_before});
  c.conditions.push_back(
      {"every joint's largest jump <= 1.5x its real 99.9th-percentile jump", ratio <= 1.5});
  Judge(&c);
  Plot plot;
  plot.title = absl::StrFormat("Gait transition: gait 0 -> 1 at frame %d, running after %g frames",
                               switch_at, c.value);
  plot.xlabel = "frame (40 fps)";
  plot.ylabel = "joint angle (degrees)";
  plot.y2label = "classified gait (0 walk, 1 run)";
  plot.series.push_back(
      Lines("left hip femur.rx", {TimeSeries(trace->angles.col(lab.left_hip()))}, "#2ca02c", 2));
  plot.series.push_back(
      Lines("right hip femur.rx", {TimeSeries(trace->angles.col(lab.right_hip()))}, "#1f77b4", 2));
  // The joint that jumps most without the blend, with and without it.
  const std::string raw_name = lab.BodyBone(static_cast<int>(raw_worst));
  plot.series.push_back(Lines(absl::StrCat(raw_name, " (worst joint)"),
                              {TimeSeries(body.col(raw_worst))}, "#9467bd", 1.5));
  if (raw) {
    plot.series.push_back(Lines(absl::StrCat(raw_name, " without the transition blend"),
                                {TimeSeries(lab.Body(raw->angles).col(raw_worst))}, "#c5b0d5",
                                1.2));
  }
  VectorXd cls(frames);
  for (int t = 0; t < frames; ++t) cls(t) = labels[t] == lab.run_label() ? 1 : 0;
  Series s = Lines("classified as running", {TimeSeries(cls)}, "#d62728", 1.5);
  s.on_y2 = true;
  plot.series.push_back(s);
  plot.vertical_marks = {double(switch_at)};
  if (detected >= 0) plot.vertical_marks.push_back(detected);
  plot.mark_labels = {"gait 0 -> 1", "running"};
  Render(lab, plot, "3_gait_transition", &c);
  return c;
}

// ---- 4. hysteresis -----------------------------------------------------------------------------

CheckResult Hysteresis(const Lab& lab) {
  CheckResult c;
  c.name = "4_hysteresis";
  c.measure = "mean gait at walk->run minus at run->walk";
  c.comparison = ">";
  c.threshold = 0;
  std::vector<MatrixXd> codes;
  for (const auto& clip : lab.clips()) {
    if (clip.label == lab.walk_label() || clip.label == lab.run_label())
      codes.push_back(clip.codes);
  }
  auto pca = analysis::FitPca(Stack(codes), 1);
  if (!pca.ok()) return Failed(c, pca.status());
  const int settle = 80, ramp = 200, hold = 80;
  const int up_start = settle, up_end = settle + ramp, down_start = up_end + hold,
            down_end = down_start + ramp, frames = down_end + hold;
  auto gait_at = [&](int t) {
    if (t < up_start) return 0.0;
    if (t < up_end) return double(t - up_start) / ramp;
    if (t < down_start) return 1.0;
    if (t < down_end) return 1.0 - double(t - down_start) / ramp;
    return 0.0;
  };
  const int runs = lab.options().quick ? 3 : 6;
  std::vector<double> ups, downs;
  std::vector<MatrixXd> up_curves, down_curves;
  for (int r = 0; r < runs; ++r) {
    GeneratorOptions o = lab.BaseOptions(200 + r);
    o.start_clip = "walk";
    o.start_frame = 3 + 11 * r;
    auto trace = lab.Run(o, frames, [&](int t) { return lab.GaitMix(gait_at(t)); });
    if (!trace.ok()) return Failed(c, trace.status());
    const std::vector<int> labels = lab.Classify(trace->angles);
    // Switch = first frame from which the gait holds for kStayFrames; a ramp that never switches
    // counts at its end value (the switch happened during the hold, or never).
    const int up = FirstSettled(labels, lab.run_label(), up_start, down_start);
    std::vector<int> not_run(labels.size());
    for (size_t t = 0; t < labels.size(); ++t) not_run[t] = labels[t] != lab.run_label();
    const int down = FirstSettled(not_run, 1, down_start, frames);
    ups.push_back(up < 0 ? 1.0 : gait_at(up));
    downs.push_back(down < 0 ? 0.0 : gait_at(down));
    const MatrixXd pc = pca->Project(trace->codes);
    MatrixXd upc(ramp + hold, 2), downc(ramp + hold, 2);
    for (int t = 0; t < ramp + hold; ++t) {
      upc.row(t) << gait_at(up_start + t) + 0 * t, pc(up_start + t, 0);
      downc.row(t) << gait_at(down_start + t), pc(down_start + t, 0);
    }
    up_curves.push_back(upc);
    down_curves.push_back(downc);
  }
  const double mean_up = std::accumulate(ups.begin(), ups.end(), 0.0) / runs;
  const double mean_down = std::accumulate(downs.begin(), downs.end(), 0.0) / runs;
  c.value = mean_up - mean_down;
  c.details = {{"runs", double(runs)},
               {"mean_gait_walk_to_run", mean_up},
               {"mean_gait_run_to_walk", mean_down}};
  int inverted = 0;
  for (int r = 0; r < runs; ++r) {
    c.details.push_back({absl::StrCat("run", r, "_up"), ups[r]});
    c.details.push_back({absl::StrCat("run", r, "_down"), downs[r]});
    inverted += ups[r] <= downs[r];
  }
  c.details.push_back({"runs_without_hysteresis", double(inverted)});
  Judge(&c);
  Plot plot;
  plot.title = absl::StrFormat(
      "Hysteresis: walk->run at gait %.2f, run->walk at %.2f (mean of %d ramps of 5 s)", mean_up,
      mean_down, runs);
  plot.xlabel = "gait parameter (0 walk, 1 run)";
  plot.ylabel = "PC1 of the codes (walk+run training codes)";
  plot.series.push_back(Lines("ramp 0 -> 1", up_curves, "#d62728", 1.2));
  plot.series.push_back(Lines("ramp 1 -> 0", down_curves, "#1f77b4", 1.2));
  plot.vertical_marks = {mean_up, mean_down};
  plot.mark_labels = {"mean walk->run", "mean run->walk"};
  Render(lab, plot, "4_hysteresis", &c);
  return c;
}

// ---- 5. stochastic paths -----------------------------------------------------------------------

CheckResult StochasticPaths(const Lab& lab) {
  CheckResult c;
  c.name = "5_stochastic_paths";
  c.measure = "mean pairwise path distance / walk-run distance";
  c.comparison = ">=";
  c.threshold = 0.1;
  std::vector<MatrixXd> walk_codes, run_codes, both;
  for (const auto& clip : lab.clips()) {
    if (clip.label == lab.walk_label()) walk_codes.push_back(clip.codes);
    if (clip.label == lab.run_label()) run_codes.push_back(clip.codes);
  }
  both = walk_codes;
  both.insert(both.end(), run_codes.begin(), run_codes.end());
  auto pca = analysis::FitPca(Stack(both), 3);
  if (!pca.ok()) return Failed(c, pca.status());
  const VectorXd walk_centre = pca->Project(Stack(walk_codes)).colwise().mean().transpose();
  const VectorXd run_centre = pca->Project(Stack(run_codes)).colwise().mean().transpose();
  const double scale = (walk_centre - run_centre).norm();
  const int switch_at = 3, window = 40, frames = 160;
  std::vector<MatrixXd> paths;
  int reached = 0;
  for (int k = 0; k < 4; ++k) {
    GeneratorOptions o = lab.BaseOptions(300 + k);  // same start state and controls, own seed
    o.start_clip = "walk";
    o.start_frame = 20;
    auto trace = lab.Run(o, frames, [&](int t) { return lab.GaitMix(t < switch_at ? 0 : 1); });
    if (!trace.ok()) return Failed(c, trace.status());
    const std::vector<int> labels = lab.Classify(trace->angles);
    reached += FirstSettled(labels, lab.run_label(), switch_at, frames - kStayFrames) >= 0;
    paths.push_back(pca->Project(trace->codes));
  }
  double sum = 0;
  int pairs = 0;
  for (int a = 0; a < 4; ++a) {
    for (int b = a + 1; b < 4; ++b, ++pairs) {
      sum += (paths[a].middleRows(switch_at, window) - paths[b].middleRows(switch_at, window))
                 .rowwise()
                 .norm()
                 .mean();
    }
  }
  const double mean_distance = sum / pairs;
  // Same seed twice: the generator must be deterministic, so the spread is the seeds' doing.
  GeneratorOptions o = lab.BaseOptions(300);
  o.start_clip = "walk";
  o.start_frame = 20;
  auto again =
      lab.Run(o, switch_at + window, [&](int t) { return lab.GaitMix(t < switch_at ? 0 : 1); });
  if (!again.ok()) return Failed(c, again.status());
  const double repeat = (pca->Project(again->codes) - paths[0].topRows(switch_at + window)).norm();
  c.value = mean_distance / scale;
  c.details = {{"mean_pairwise_distance_pca", mean_distance},
               {"walk_run_centroid_distance_pca", scale},
               {"transitions_reaching_running", double(reached)},
               {"same_seed_difference", repeat}};
  c.conditions.push_back({"all four reach running", reached == 4});
  c.conditions.push_back({"same seed gives the same path", repeat < 1e-6});
  Judge(&c);
  Plot plot;
  plot.three_d = true;
  plot.title = "Stochastic paths: four walk->run transitions, same start and control, own seeds";
  plot.xlabel = "PC1";
  plot.ylabel = "PC2";
  plot.zlabel = "PC3";
  const char* colors[] = {"#d62728", "#2ca02c", "#1f77b4", "#ff7f0e"};
  plot.series.push_back(
      Points("walking training codes", {pca->Project(Stack(walk_codes))}, "#c7e9c0", 0.3));
  plot.series.push_back(
      Points("running training codes", {pca->Project(Stack(run_codes))}, "#fcbba1", 0.3));
  for (int k = 0; k < 4; ++k) {
    plot.series.push_back(
        {absl::StrCat("transition, seed ", k + 1), {paths[k]}, "lines", colors[k], 2});
  }
  Render(lab, plot, "5_stochastic_paths", &c);
  return c;
}

// ---- 6. bend and interruption ------------------------------------------------------------------

CheckResult BendInterruption(const Lab& lab, const ReferenceWalk& ref) {
  CheckResult c;
  c.name = "6_bend_interruption";
  c.measure = "held bend's motion / walking's (RMS deg/frame)";
  c.comparison = "<=";
  c.threshold = 0.25;
  if (lab.bend_label() < 0) {
    return Failed(c, absl::FailedPreconditionError("model has no 'bend' control"));
  }
  std::vector<MatrixXd> all, walk, run, bend;
  std::vector<MatrixXd> walk_angles, run_angles, bend_angles;
  for (const auto& clip : lab.clips()) {
    all.push_back(clip.codes);
    if (clip.label == lab.walk_label()) {
      walk.push_back(clip.codes);
      walk_angles.push_back(clip.angles);
    }
    if (clip.label == lab.run_label()) {
      run.push_back(clip.codes);
      run_angles.push_back(clip.angles);
    }
    if (clip.label == lab.bend_label()) {
      bend.push_back(clip.codes);
      bend_angles.push_back(clip.angles);
    }
  }
  auto pca = analysis::FitPca(Stack(all), 2);
  if (!pca.ok()) return Failed(c, pca.status());
  const MatrixXd walk_p = pca->Project(Stack(walk)), run_p = pca->Project(Stack(run)),
                 bend_p = pca->Project(Stack(bend));
  // Depth of a bend: how far the trunk pitches (the root's rx, heading-relative in root-motion
  // models) from its mean in the decoded walking clips toward the decoded training bend's extreme,
  // as a fraction of that extreme: 1 = as deep as the training bend, 0 = upright as in walking.
  // Read off the body, not the codes: in code space (closest approach to the deepest training
  // bend's PCA point) an upright stand lies half way from walking to the deep bend, so a model
  // that only stopped and stood scored 0.56.
  const int pitch = lab.root_pitch();
  const double walk_pitch = Stack(walk_angles).col(pitch).mean();
  const VectorXd bend_pitch = Stack(bend_angles).col(pitch);
  Eigen::Index far = 0;
  (bend_pitch.array() - walk_pitch).abs().maxCoeff(&far);
  const double full_bend = bend_pitch(far) - walk_pitch;  // signed: the bend's direction
  auto depth_at = [&](const MatrixXd& angles, int t) {
    return (angles(t, pitch) - walk_pitch) / full_bend;
  };
  auto depth = [&](const MatrixXd& angles, int from, int to) {
    double deepest = -std::numeric_limits<double>::infinity();
    for (int t = from; t < std::min<int>(to, angles.rows()); ++t) {
      deepest = std::max(deepest, depth_at(angles, t));
    }
    return deepest;
  };
  // The first training bend's own depth 0.4 s and 1 s after its first frame: what a model bending
  // like the data reaches before each interruption.
  const MatrixXd& bend_clip = bend_angles.front();
  const double real_at_earlier = depth(bend_clip, 0, 17),
               real_at_interrupted = depth(bend_clip, 0, 41);
  const MatrixXd all_run_angles = Stack(run_angles);
  const double run_depth = depth(all_run_angles, 0, static_cast<int>(all_run_angles.rows()));
  const int walk_frames = 80, run_frames = 160;
  // A body keeps moving for a moment after the switch: the depth counts until 0.5 s after it.
  const int carry_frames = 20;
  const std::vector<std::pair<std::string, int>> variants = {
      {"completed (bend 4 s)", 160}, {"interrupted (bend 1 s)", 40}, {"earlier (bend 0.4 s)", 16}};
  // Depth against seconds since the bend control's first frame, for the second picture.
  auto depth_curve = [&](const MatrixXd& angles, int from, int to) {
    MatrixXd curve(to - from, 2);
    for (int t = from; t < to; ++t)
      curve.row(t - from) << (t - from) / lab.model().fps, depth_at(angles, t);
    return curve;
  };
  // Walk, then bend for `bend_frames`, then run; same seed for every schedule.
  auto walk_bend_run = [&](int bend_frames) {
    GeneratorOptions o = lab.BaseOptions(400);
    o.start_clip = "walk";
    return lab.Run(o, walk_frames + bend_frames + run_frames, [&](int t) {
      if (t < walk_frames) return model::Named(lab.labels()[lab.walk_label()]);
      if (t < walk_frames + bend_frames) return model::Named(lab.labels()[lab.bend_label()]);
      return model::Named(lab.labels()[lab.run_label()]);
    });
  };
  std::vector<double> depths;
  std::vector<MatrixXd> paths, depth_curves;
  int all_running = 0;
  for (size_t v = 0; v < variants.size(); ++v) {
    const int bend_frames = variants[v].second;
    const int frames = walk_frames + bend_frames + run_frames;
    auto trace = walk_bend_run(bend_frames);
    if (!trace.ok()) return Failed(c, trace.status());
    depths.push_back(depth(trace->angles, walk_frames, walk_frames + bend_frames + carry_frames));
    depth_curves.push_back(depth_curve(trace->angles, walk_frames, frames));
    const std::vector<int> labels = lab.Classify(trace->angles);
    int run_count = 0;
    for (int t = frames - 40; t < frames; ++t) run_count += labels[t] == lab.run_label();
    all_running += run_count >= 30;
    paths.push_back(pca->Project(trace->codes));
  }
  // Fixed point: hold the bend for 8 s (6 s quick); how much the body still moves in the last
  // second.
  const int hold = lab.options().quick ? 240 : 320;
  GeneratorOptions o = lab.BaseOptions(401);
  o.start_clip = "walk";
  auto held = lab.Run(o, walk_frames + hold, [&](int t) {
    return model::Named(lab.labels()[t < walk_frames ? lab.walk_label() : lab.bend_label()]);
  });
  if (!held.ok()) return Failed(c, held.status());
  const double held_motion = analysis::RmsFrameMotion(lab.Body(held->angles).bottomRows(40));
  // Not judged: the depth when the run control comes sooner than the earlier variant's 0.4 s,
  // i.e. how early a switch has to come for the path to turn before the bending region.
  std::vector<std::pair<std::string, double>> sooner;
  std::vector<MatrixXd> sooner_curves;
  for (const int bend_frames : {4, 8, 12}) {
    auto trace = walk_bend_run(bend_frames);
    if (!trace.ok()) return Failed(c, trace.status());
    sooner.emplace_back(
        absl::StrFormat("depth_if_run_after_%.1fs", bend_frames / lab.model().fps),
        depth(trace->angles, walk_frames, walk_frames + bend_frames + carry_frames));
    sooner_curves.push_back(
        depth_curve(trace->angles, walk_frames, walk_frames + bend_frames + run_frames));
  }
  const double walk_motion = analysis::RmsFrameMotion(lab.Body(ref.trace.angles).bottomRows(160));
  c.value = held_motion / walk_motion;
  c.details = {{"depth_completed", depths[0]},
               {"depth_interrupted", depths[1]},
               {"depth_earlier", depths[2]},
               {"depth_held_end", depth_at(held->angles, held->angles.rows() - 1)},
               {"training_bend_depth_by_0.4s", real_at_earlier},
               {"training_bend_depth_by_1s", real_at_interrupted},
               {"training_run_depth_max", run_depth},
               {"training_bend_pitch_deg", full_bend},
               {"variants_ending_running", double(all_running)},
               {"held_bend_rms_motion_deg", held_motion},
               {"walking_rms_motion_deg", walk_motion}};
  for (const auto& [name, value] : sooner) c.details.emplace_back(name, value);
  // The paper's Fig. 8: the completed bend and the one interrupted after 1 s both reach the
  // bending region (the training bend is at its bottom by then); switched after 0.4 s the path
  // turns before reaching it (the training bend, which stands for 0.3 s before it goes down, is
  // not yet half way down at 0.4 s: training_bend_depth_by_0.4s).
  constexpr double kBendingRegion = 0.5;
  c.conditions.push_back({"completed and interrupted reach half the training bend's depth",
                          depths[0] >= kBendingRegion && depths[1] >= kBendingRegion});
  c.conditions.push_back({"earlier turns before it (shallower than half, and than interrupted)",
                          depths[2] < kBendingRegion && depths[2] < depths[1]});
  c.conditions.push_back({"all three end running", all_running == 3});
  Judge(&c);
  Plot plot;
  plot.title = "Bend and interruption: walk -> bend -> run, switching to run at three times";
  plot.xlabel = "PC1 (all training codes)";
  plot.ylabel = "PC2";
  plot.series.push_back(Points("walking (training)", {walk_p}, "#a1d99b", 0.35));
  plot.series.push_back(Points("bending (training)", {bend_p}, "#9ecae1", 0.35));
  plot.series.push_back(Points("running (training)", {run_p}, "#fcbba1", 0.35));
  const char* colors[] = {"#08306b", "#7a0177", "#e6550d"};
  for (size_t v = 0; v < variants.size(); ++v) {
    plot.series.push_back({variants[v].first, {paths[v]}, "lines", colors[v], 2.2});
  }
  const std::string held_title = absl::StrCat("bend held ", hold / lab.model().fps, " s");
  plot.series.push_back(Lines(held_title, {pca->Project(held->codes)}, "#636363", 1));
  Render(lab, plot, "6_bend_interruption", &c);

  Plot depth_plot;
  depth_plot.title = "Bend depth: trunk pitch toward the training bend's, from the bend control on";
  depth_plot.xlabel = "seconds since the bend control";
  depth_plot.ylabel = "depth (0 = walking's pitch, 1 = the training bend's deepest)";
  const double seconds = (hold - 1) / lab.model().fps;
  depth_plot.series.push_back({"training bend (from its first frame)",
                               {depth_curve(bend_clip, 0, static_cast<int>(bend_clip.rows()))},
                               "lines",
                               "#9ecae1",
                               3});
  MatrixXd region(2, 2);
  region << 0, kBendingRegion, seconds, kBendingRegion;
  depth_plot.series.push_back({"half the training bend's depth", {region}, "lines", "#bdbdbd", 1});
  for (size_t v = 0; v < variants.size(); ++v) {
    depth_plot.series.push_back({variants[v].first, {depth_curves[v]}, "lines", colors[v], 2});
  }
  depth_plot.series.push_back(Lines(
      held_title, {depth_curve(held->angles, walk_frames, walk_frames + hold)}, "#636363", 1));
  depth_plot.series.push_back(
      Lines("sooner: run after 0.1 / 0.2 / 0.3 s (not judged)", sooner_curves, "#fdae6b", 1));
  for (size_t v = 0; v < variants.size(); ++v) {
    depth_plot.vertical_marks.push_back(variants[v].second / lab.model().fps);
    depth_plot.mark_labels.push_back(
        absl::StrCat("run (", variants[v].second / lab.model().fps, " s)"));
  }
  Render(lab, depth_plot, "6_bend_pitch", &c, /*more=*/true);
  return c;
}

// ---- beyond the paper: motion quality vs held-out real clips -----------------------------------

std::vector<CheckResult> Quality(const Lab& lab, const ReferenceWalk& ref) {
  std::vector<CheckResult> out;
  const std::vector<std::string> walks = {"02_01", "02_02", "16_15", "16_16",
                                          "16_21", "16_22", "16_31", "16_32"};
  const std::vector<std::string> runs = {"02_03", "16_35", "16_36", "16_45",
                                         "16_46", "16_55", "16_56"};
  // Generated: the reference walk after settling, and a run held after a transition.
  GeneratorOptions o = lab.BaseOptions(500);
  o.start_clip = "run";
  auto run_trace = lab.Run(o, 400, [&](int) { return lab.GaitMix(1); });
  for (int kind = 0; kind < 2; ++kind) {
    const bool walking = kind == 0;
    CheckResult npss, jerk, range;
    const std::string what = walking ? "walk" : "run";
    npss.name = absl::StrCat("q_npss_", what);
    npss.measure = absl::StrCat("NPSS generated vs held-out ", what, "s (Hz)");
    jerk.name = absl::StrCat("q_jerk_", what);
    jerk.measure = absl::StrCat("mean |jerk| generated / held-out ", what, "s");
    range.name = absl::StrCat("q_range_", what);
    range.measure = absl::StrCat("mean joint range generated / held-out ", what, "s");
    if (!walking && !run_trace.ok()) {
      out.push_back(Failed(npss, run_trace.status()));
      continue;
    }
    const MatrixXd generated = lab.Body(
        walking ? MatrixXd(ref.trace.angles.bottomRows(ref.trace.angles.rows() - ref.settle))
                : MatrixXd(run_trace->angles.bottomRows(320)));
    // Runs are short (1.1-1.6 s): a 1 s spectral window fits every clip.
    analysis::SpectrumOptions spectrum{walking ? 64 : 40, lab.model().fps};
    std::vector<double> npss_gen, npss_train, jerk_real, span_real_mean;
    Eigen::VectorXd span_real = Eigen::VectorXd::Zero(generated.cols());
    int loaded = 0;
    for (const std::string& clip : walking ? walks : runs) {
      auto real = lab.LoadReal(clip);
      if (!real.ok()) continue;
      const MatrixXd body = lab.Body(*real);
      auto n = analysis::Npss(body, generated, spectrum);
      if (!n.ok()) continue;
      npss_gen.push_back(*n);
      jerk_real.push_back(analysis::MeanAbsoluteJerk(body));
      span_real += analysis::JointRanges(body).span();
      ++loaded;
      // Reference: how far the training subject's own decoded clips are from the held-out ones.
      for (const auto& tc : lab.clips()) {
        if (tc.label != (walking ? lab.walk_label() : lab.run_label())) continue;
        auto t = analysis::Npss(body, lab.Body(tc.angles), spectrum);
        if (t.ok()) npss_train.push_back(*t);
      }
    }
    if (loaded == 0) {
      out.push_back(Failed(
          npss, absl::NotFoundError("no held-out clips readable in " + lab.options().data_dir)));
      continue;
    }
    auto mean = [](const std::vector<double>& v) {
      return v.empty() ? NAN : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
    };
    npss.value = mean(npss_gen);
    npss.details = {{"held_out_clips", double(loaded)},
                    {"training_clips_vs_held_out", mean(npss_train)}};
    jerk.value = analysis::MeanAbsoluteJerk(generated) / mean(jerk_real);
    jerk.details = {{"generated_deg_per_frame3", analysis::MeanAbsoluteJerk(generated)},
                    {"held_out_deg_per_frame3", mean(jerk_real)}};
    span_real /= loaded;
    const Eigen::VectorXd span_gen = analysis::JointRanges(generated).span();
    std::vector<double> ratios;
    for (Eigen::Index j = 0; j < span_gen.size(); ++j) {
      if (span_real(j) >= 5) ratios.push_back(span_gen(j) / span_real(j));  // moving joints only
    }
    range.value = mean(ratios);
    // The real data's own figures, measured the same way: the training subject's captures and
    // their decoded (part-RBM mean-field) codes against the held-out subjects. Generated motion
    // can at best match the decoded training clips.
    auto range_ratio = [&](const std::vector<MatrixXd>& clips) {
      if (clips.empty()) return double(NAN);
      Eigen::VectorXd span = Eigen::VectorXd::Zero(generated.cols());
      for (const MatrixXd& body : clips) span += analysis::JointRanges(body).span();
      span /= static_cast<double>(clips.size());
      std::vector<double> r;
      for (Eigen::Index j = 0; j < span.size(); ++j) {
        if (span_real(j) >= 5) r.push_back(span(j) / span_real(j));
      }
      return mean(r);
    };
    std::vector<MatrixXd> training_real, training_decoded;
    for (const auto& tc : lab.clips()) {
      if (tc.label != (walking ? lab.walk_label() : lab.run_label())) continue;
      training_decoded.push_back(lab.Body(tc.angles));
      auto real = lab.LoadReal(tc.name);
      if (real.ok()) training_real.push_back(lab.Body(*real));
    }
    range.details = {{"joints_compared", double(ratios.size())},
                     {"min_ratio", Percentile(ratios, 0)},
                     {"max_ratio", Percentile(ratios, 1)},
                     {"training_clips_real_vs_held_out", range_ratio(training_real)},
                     {"training_clips_decoded_vs_held_out", range_ratio(training_decoded)}};
    for (CheckResult* r : {&npss, &jerk, &range}) {
      Judge(r);
      out.push_back(*r);
    }
  }
  return out;
}

}  // namespace

model::GeneratorOptions SuiteGeneratorOptions(const model::Model& model, const Options& options) {
  model::GeneratorOptions o = model::ModelGeneratorOptions(model);
  if (options.feedback_noise >= 0) o.feedback_noise = options.feedback_noise;
  if (options.feedback_sampling >= 0) o.feedback_sampling = options.feedback_sampling;
  if (options.control_prior >= 0) o.control_prior = options.control_prior;
  if (options.gibbs_steps >= 1) o.gibbs_steps = options.gibbs_steps;
  if (options.transition_halflife_s >= 0) o.transition_halflife_s = options.transition_halflife_s;
  return o;
}

std::vector<CheckResult> RunAll(std::shared_ptr<const model::Model> model, const Options& options) {
  std::vector<CheckResult> results;
  auto lab = Lab::Create(model, options);
  if (!lab.ok()) {
    for (const char* name : {"1_limit_cycle", "2_leg_sync", "3_gait_transition", "4_hysteresis",
                             "5_stochastic_paths", "6_bend_interruption"}) {
      CheckResult c;
      c.name = name;
      c.comparison = "n/a";
      results.push_back(Failed(c, lab.status()));
    }
    return results;
  }
  auto ref = MakeReferenceWalk(*lab);
  if (!ref.ok()) {
    CheckResult c;
    c.name = "0_reference_walk";
    c.comparison = "n/a";
    results.push_back(Failed(c, ref.status()));
    return results;
  }
  std::string jump_source;
  const Eigen::VectorXd training_jump = TrainingJumpReference(*lab, &jump_source);
  results.push_back(LimitCycle(*lab, *ref));
  results.push_back(LegSync(*lab, *ref));
  results.push_back(GaitTransition(*lab, training_jump));
  results.push_back(Hysteresis(*lab));
  results.push_back(StochasticPaths(*lab));
  results.push_back(BendInterruption(*lab, *ref));
  for (CheckResult& q : Quality(*lab, *ref)) results.push_back(std::move(q));
  CheckResult info;
  info.name = "i_classifier";
  info.measure = "gait classifier accuracy on training windows";
  info.value = lab->classifier_accuracy();
  Judge(&info);
  results.push_back(info);
  return results;
}

}  // namespace tdbn::experiments
