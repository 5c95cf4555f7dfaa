#include "core/model/tdbn.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/model/crbm.h"
#include "core/model/decoder.h"

namespace tdbn::model {
namespace {

constexpr const char* kPartNames[data::kNumBodyParts] = {"trunk", "left_arm", "right_arm",
                                                         "left_leg", "right_leg"};

// `conditioned_on_past`: the layer has a past (the CRBM), so past_noise applies to it.
void RecordCd(const std::string& prefix, const CdOptions& o, bool conditioned_on_past,
              std::map<std::string, std::string>* out) {
  (*out)[prefix + ".epochs"] = absl::StrCat(o.epochs);
  (*out)[prefix + ".batch_size"] = absl::StrCat(o.batch_size);
  (*out)[prefix + ".cd_k"] = absl::StrCat(o.cd_k);
  (*out)[prefix + ".learning_rate"] = absl::StrFormat("%g", o.learning_rate);
  (*out)[prefix + ".initial_momentum"] = absl::StrFormat("%g", o.initial_momentum);
  (*out)[prefix + ".final_momentum"] = absl::StrFormat("%g", o.final_momentum);
  (*out)[prefix + ".momentum_switch_epoch"] = absl::StrCat(o.momentum_switch_epoch);
  (*out)[prefix + ".weight_decay"] = absl::StrFormat("%g", o.weight_decay);
  (*out)[prefix + ".init_weight_stddev"] = absl::StrFormat("%g", o.init_weight_stddev);
  if (conditioned_on_past) (*out)[prefix + ".past_noise"] = absl::StrFormat("%g", o.past_noise);
}

}  // namespace

std::vector<ControlDef> MakeControls(const std::vector<std::string>& labels,
                                     const TrainingConfig& config) {
  std::vector<ControlDef> controls;
  const int n = static_cast<int>(labels.size());
  for (int i = 0; i < n; ++i) {
    ControlDef def;
    def.name = labels[i];
    if (n == 1) {
      def.pattern = VectorF();
    } else if (n == 2) {
      def.pattern = VectorF::Constant(config.gait_control_units, static_cast<float>(i));
    } else {
      def.pattern = VectorF::Zero(n * config.control_units_per_motion);
      def.pattern.segment(i * config.control_units_per_motion, config.control_units_per_motion)
          .setOnes();
    }
    controls.push_back(std::move(def));
  }
  return controls;
}

MatrixF EncodeFrames(const Model& model, const data::FeatureMatrix& features) {
  MatrixF codes(model.code_size(), features.rows());
  int offset = 0;
  for (int p = 0; p < data::kNumBodyParts; ++p) {
    const auto& index = model.layout.part_features[p];
    MatrixF visible(index.size(), features.rows());
    for (size_t i = 0; i < index.size(); ++i) visible.row(i) = features.col(index[i]).transpose();
    MatrixF hidden;
    RbmHiddenProbabilities(model.parts[p], visible, &hidden);
    codes.middleRows(offset, hidden.rows()) = hidden;
    offset += static_cast<int>(hidden.rows());
  }
  return codes;
}

absl::StatusOr<Model> TrainTdbn(const data::Dataset& dataset, const TrainingConfig& config,
                                const ProgressCallback& on_progress) {
  const data::ChannelLayout& layout = dataset.layout;
  const int num_features = layout.num_features();
  if (dataset.clips.empty())
    return absl::InvalidArgumentError("training: the dataset has no clips");
  if (dataset.labels.empty())
    return absl::InvalidArgumentError("training: the dataset has no labels");
  if (config.part_hidden < 1 || config.part_hidden > 4096) {
    return absl::InvalidArgumentError(
        absl::StrCat("training: part_hidden ", config.part_hidden, " out of range [1, 4096]"));
  }
  if (config.gait_control_units < 1 || config.gait_control_units > 4096 ||
      config.control_units_per_motion < 1 || config.control_units_per_motion > 4096 ||
      config.num_free_hidden < 0 || config.num_free_hidden > 4096) {
    return absl::InvalidArgumentError(absl::StrCat(
        "training: control / hidden unit counts out of range [1, 4096] (gait units ",
        config.gait_control_units, ", units per motion ", config.control_units_per_motion,
        ", free hidden ", config.num_free_hidden, " in [0, 4096])"));
  }
  if (config.order < 1 || config.order > kMaxOrder) {
    return absl::InvalidArgumentError(
        absl::StrCat("training: order ", config.order, " out of range [1, ", kMaxOrder, "]"));
  }
  int num_frames = 0;
  for (const data::Clip& clip : dataset.clips) {
    if (clip.features.cols() != num_features) {
      return absl::InvalidArgumentError(absl::StrCat("training: clip ", clip.name, " has ",
                                                     clip.features.cols(), " features, expected ",
                                                     num_features));
    }
    if (clip.label_index < 0 || clip.label_index >= static_cast<int>(dataset.labels.size())) {
      return absl::InvalidArgumentError(
          absl::StrCat("training: clip ", clip.name, " has label index ", clip.label_index));
    }
    if (!clip.features.allFinite()) {
      return absl::InvalidArgumentError(
          absl::StrCat("training: clip ", clip.name, " has NaN or Inf features"));
    }
    // Each clip becomes a seed clip, which needs a past of `order` frames and one to follow it;
    // found out here, before training, rather than by Model::Validate after it.
    if (clip.features.rows() <= config.order) {
      return absl::InvalidArgumentError(absl::StrCat(
          "training: clip ", clip.name, " has ", clip.features.rows(), " frames at ", dataset.fps,
          " fps, and order ", config.order, " needs more than ", config.order));
    }
    num_frames += static_cast<int>(clip.features.rows());
  }

  Model model;
  model.layout = layout;
  model.normalizer = dataset.normalizer;
  model.fps = dataset.fps;
  model.controls = MakeControls(dataset.labels, config);
  const int num_stages = data::kNumBodyParts + 1;

  // Part RBMs: every frame of every clip, each part's own features.
  for (int p = 0; p < data::kNumBodyParts; ++p) {
    const auto& index = layout.part_features[p];
    if (index.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("training: part ", kPartNames[p], " is empty"));
    }
    MatrixF frames(index.size(), num_frames);
    int column = 0;
    for (const data::Clip& clip : dataset.clips) {
      for (size_t i = 0; i < index.size(); ++i) {
        if (index[i] < 0 || index[i] >= num_features) {
          return absl::InvalidArgumentError("training: layout feature index out of range");
        }
        frames.row(i).segment(column, clip.features.rows()) =
            clip.features.col(index[i]).transpose();
      }
      column += static_cast<int>(clip.features.rows());
    }
    CdOptions options = config.part_rbm;
    options.seed = config.seed * 1000003 + p;
    absl::StatusOr<RbmParams> rbm =
        TrainRbm(frames, config.part_hidden, options, [&](const EpochReport& report) {
          if (on_progress) on_progress({kPartNames[p], p, num_stages, report});
        });
    if (!rbm.ok()) {
      return absl::Status(rbm.status().code(), absl::StrCat("training part ", kPartNames[p], ": ",
                                                            rbm.status().message()));
    }
    model.parts[p] = *std::move(rbm);
    if (config.part_decoder == PartDecoder::kLeastSquares) {
      MatrixF hidden;
      RbmHiddenProbabilities(model.parts[p], frames, &hidden);
      absl::StatusOr<LinearDecoder> decoder = FitLinearDecoder(hidden, frames);
      if (!decoder.ok()) {
        return absl::Status(decoder.status().code(),
                            absl::StrCat("fitting the decoder of part ", kPartNames[p], ": ",
                                         decoder.status().message()));
      }
      model.decoders[p] = *std::move(decoder);
    }
  }

  // CRBM on the mean-field codes of each clip.
  std::vector<MatrixF> codes;
  codes.reserve(dataset.clips.size());
  for (const data::Clip& clip : dataset.clips) codes.push_back(EncodeFrames(model, clip.features));
  std::vector<CrbmSequence> sequences;
  for (size_t i = 0; i < dataset.clips.size(); ++i) {
    sequences.push_back({&codes[i], model.controls[dataset.clips[i].label_index].pattern});
  }
  CrbmShape shape;
  shape.order = config.order;
  shape.num_control = static_cast<int>(model.controls[0].pattern.size());
  shape.num_free_hidden = config.num_free_hidden;
  CdOptions options = config.crbm;
  options.seed = config.seed * 1000003 + data::kNumBodyParts;
  absl::StatusOr<CrbmParams> crbm =
      TrainCrbm(sequences, shape, options, [&](const EpochReport& report) {
        if (on_progress) on_progress({"crbm", data::kNumBodyParts, num_stages, report});
      });
  if (!crbm.ok()) {
    return absl::Status(crbm.status().code(),
                        absl::StrCat("training the CRBM: ", crbm.status().message()));
  }
  model.crbm = *std::move(crbm);

  for (size_t i = 0; i < dataset.clips.size(); ++i) {
    model.seed_clips.push_back(
        {dataset.clips[i].name, dataset.clips[i].label, std::move(codes[i])});
  }
  auto& hp = model.hyper_parameters;
  hp["seed"] = absl::StrCat(config.seed);
  hp["part_hidden"] = absl::StrCat(config.part_hidden);
  hp["order"] = absl::StrCat(config.order);
  hp["num_control"] = absl::StrCat(shape.num_control);
  hp["num_free_hidden"] = absl::StrCat(config.num_free_hidden);
  hp["training_frames"] = absl::StrCat(num_frames);
  hp["part_decoder"] = config.part_decoder == PartDecoder::kLeastSquares ? "least_squares" : "tied";
  RecordCd("part_rbm", config.part_rbm, /*conditioned_on_past=*/false, &hp);
  RecordCd("crbm", config.crbm, /*conditioned_on_past=*/true, &hp);
  if (absl::Status s = model.Validate(); !s.ok()) {
    return absl::InternalError(absl::StrCat("training produced an invalid model: ", s.message()));
  }
  return model;
}

}  // namespace tdbn::model
