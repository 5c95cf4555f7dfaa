// What tdbn-train does, as a library: recipe -> clips read from disk (hashed as read) -> dataset ->
// trained model with provenance. The command-line tool adds flags, progress display and the write.
#ifndef TDBN_TOOLS_TRAIN_TRAIN_PIPELINE_H_
#define TDBN_TOOLS_TRAIN_TRAIN_PIPELINE_H_

#include <cstdint>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "core/io/recipe.h"
#include "core/model/model.h"
#include "core/model/tdbn.h"

namespace tdbn::train {

struct PipelineOptions {
  std::optional<uint64_t> seed;  // overrides the recipe's
  double epochs_scale = 1.0;     // multiplies every layer's epochs (at least 1), for quick runs
  int64_t created_unix_seconds = 0;
};

// Applies the options to the recipe's schedules and seed. INVALID_ARGUMENT for a scale <= 0.
absl::Status ApplyOptions(const PipelineOptions& options, io::Recipe* recipe);

// Reads every clip file of `recipe` (once each), builds the dataset, trains, and fills the model's
// name, skeleton (the first clip's) and provenance (SHA-256 of every file read, seed, version,
// recipe text, creation time). Errors name the clip or file.
absl::StatusOr<model::Model> TrainFromRecipe(const io::Recipe& recipe,
                                             const PipelineOptions& options,
                                             const model::ProgressCallback& on_progress);

}  // namespace tdbn::train

#endif  // TDBN_TOOLS_TRAIN_TRAIN_PIPELINE_H_
