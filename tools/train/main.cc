// tdbn-train: trains a Temporal DBN from a recipe and writes it as a .tdbn model file.
//   tdbn-train --recipe models/default.recipe --out models/default.tdbn [--seed N]
//              [--epochs-scale F] [--data-root DIR]
// Exits 1 with a one-line error on any failure; the output file is written atomically at the end,
// so a failed or interrupted run never leaves a partial model.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/io/model_file.h"
#include "core/io/recipe.h"
#include "tools/cli/usage.h"
#include "tools/train/progress.h"
#include "tools/train/train_pipeline.h"

ABSL_FLAG(std::string, recipe, "",
          "training recipe (protobuf text, see proto/tdbn/file/v1/recipe.proto)");
ABSL_FLAG(std::string, out, "", "where to write the trained model (.tdbn)");
ABSL_FLAG(int64_t, seed, -1, "training seed; negative = the recipe's seed");
ABSL_FLAG(double, epochs_scale, 1.0,
          "multiply every layer's epochs by this (e.g. 0.02 for a smoke test)");
ABSL_FLAG(std::string, data_root, "",
          "resolve relative clip paths here instead of the recipe's directory");
ABSL_FLAG(bool, quiet, false, "print no progress, only the final summary or error");

namespace {

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "tdbn-train: %s\n", std::string(status.message()).c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  tdbn::cli::SetUsage(
      "trains a Temporal DBN: tdbn-train --recipe R --out M.tdbn [--seed N] [--epochs-scale F]");
  const std::vector<std::string> positional = tdbn::cli::ParseCommandLine(argc, argv);
  if (positional.size() > 1) {
    return Fail(absl::InvalidArgumentError(absl::StrCat("unexpected argument ", positional[1])));
  }
  const std::string recipe_path = absl::GetFlag(FLAGS_recipe);
  const std::string out_path = absl::GetFlag(FLAGS_out);
  if (recipe_path.empty()) return Fail(absl::InvalidArgumentError("--recipe is required"));
  if (out_path.empty()) return Fail(absl::InvalidArgumentError("--out is required"));

  // Fail before minutes of training, not after, when the model could not be written anyway.
  {
    std::filesystem::path parent = std::filesystem::path(out_path).parent_path();
    if (parent.empty()) parent = std::filesystem::current_path();
    const std::string dir = parent.string();
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec)) {
      return Fail(absl::NotFoundError(
          absl::StrCat("cannot write ", out_path, ": directory ", dir, " does not exist")));
    }
    if (std::filesystem::is_directory(out_path, ec)) {
      return Fail(absl::InvalidArgumentError(
          absl::StrCat("cannot write ", out_path, ": it is a directory")));
    }
    if (access(dir.c_str(), W_OK) != 0) {
      return Fail(absl::PermissionDeniedError(
          absl::StrCat("cannot write ", out_path, ": directory ", dir, " is not writable")));
    }
  }

  const auto start = std::chrono::steady_clock::now();
  absl::StatusOr<tdbn::io::Recipe> recipe =
      tdbn::io::ReadRecipeFile(recipe_path, {.data_root = absl::GetFlag(FLAGS_data_root)});
  if (!recipe.ok()) return Fail(recipe.status());

  tdbn::train::PipelineOptions options;
  if (absl::GetFlag(FLAGS_seed) >= 0)
    options.seed = static_cast<uint64_t>(absl::GetFlag(FLAGS_seed));
  options.epochs_scale = absl::GetFlag(FLAGS_epochs_scale);
  options.created_unix_seconds = std::chrono::duration_cast<std::chrono::seconds>(
                                     std::chrono::system_clock::now().time_since_epoch())
                                     .count();
  if (absl::Status s = tdbn::train::ApplyOptions(options, &*recipe); !s.ok()) return Fail(s);

  tdbn::train::ProgressPrinter printer(stderr, isatty(STDERR_FILENO) == 1);
  tdbn::model::ProgressCallback on_progress;
  if (!absl::GetFlag(FLAGS_quiet)) {
    on_progress = [&printer](const tdbn::model::TrainingProgress& p) { printer.Report(p); };
  }
  absl::StatusOr<tdbn::model::Model> model =
      tdbn::train::TrainFromRecipe(*recipe, options, on_progress);
  printer.Finish();
  if (!model.ok()) return Fail(model.status());
  if (absl::Status s = tdbn::io::WriteModelFile(*model, out_path); !s.ok()) return Fail(s);

  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  absl::FPrintF(stdout,
                "wrote %s: model \"%s\", %d clips, %d controls, code size %d, seed %d, %s\n",
                out_path, model->name, static_cast<int>(model->seed_clips.size()),
                static_cast<int>(model->controls.size()), model->code_size(),
                model->provenance.seed, tdbn::train::FormatDuration(seconds));
  return 0;
}
