// Trains a whole Temporal DBN from a dataset: the five part RBMs on shuffled frames, then the
// CRBM on the clips' mean-field codes with the control layer clamped to each clip's label pattern.
#ifndef TDBN_CORE_MODEL_TDBN_H_
#define TDBN_CORE_MODEL_TDBN_H_

#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/model/model.h"
#include "core/model/rbm.h"

namespace tdbn::model {

// How generated codes are turned back into features (see LinearDecoder).
enum class PartDecoder {
  kTied,          // the part RBM's mean E[v | h], as in the paper
  kLeastSquares,  // a linear readout fitted to the training frames after the RBM is trained
};

struct TrainingConfig {
  uint64_t seed = 1;
  int part_hidden = 30;  // hidden units per part RBM
  CdOptions part_rbm;    // defaults: CD-1, 300 epochs, batch 100, lr 1e-2, decay 2e-4
  CdOptions crbm = [] {
    CdOptions o;
    o.learning_rate = 1e-2f;
    return o;
  }();
  int order = 3;
  int gait_control_units = 20;        // two labels: one gait parameter shared by this many units
  int control_units_per_motion = 10;  // three or more labels: one group per label, one-hot
  int num_free_hidden = 0;
  PartDecoder part_decoder = PartDecoder::kTied;
};

struct TrainingProgress {
  std::string stage;  // "trunk", "left_arm", ..., "crbm"
  int stage_index = 0;
  int num_stages = 0;
  EpochReport epoch;
};
using ProgressCallback = std::function<void(const TrainingProgress&)>;

// The control patterns for `labels` (in dataset order) under `config`: none for one label (the
// CRBM then has no control units), a shared gait parameter for two, one-hot groups for more.
std::vector<ControlDef> MakeControls(const std::vector<std::string>& labels,
                                     const TrainingConfig& config);

// Trains the model. Fills layout, normalizer, fps, parts, crbm, controls, seed_clips and
// hyper_parameters; the caller sets name, skeleton and provenance. Deterministic per seed (the
// per-layer seeds derive from config.seed).
absl::StatusOr<Model> TrainTdbn(const data::Dataset& dataset, const TrainingConfig& config,
                                const ProgressCallback& on_progress = nullptr);

// The mean-field codes of standardised feature rows (frames x features): code_size x frames.
MatrixF EncodeFrames(const Model& model, const data::FeatureMatrix& features);

}  // namespace tdbn::model

#endif  // TDBN_CORE_MODEL_TDBN_H_
