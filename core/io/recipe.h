// Training recipes (proto/tdbn/file/v1/recipe.proto in protobuf text format) parsed and checked
// into everything tdbn-train needs: resolved clip files, dataset options and the training config.
#ifndef TDBN_CORE_IO_RECIPE_H_
#define TDBN_CORE_IO_RECIPE_H_

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/model/tdbn.h"

namespace tdbn::io {

struct RecipeClip {
  std::string name;           // "35_01", "13_29[1921:2700]"
  std::string label;          // "walk"
  std::string skeleton_path;  // resolved
  std::string motion_path;    // resolved
  double capture_fps = 120;
  int first_frame = 0;  // 0-based, inclusive, at the capture rate
  int end_frame = -1;   // exclusive; -1 = to the end
};

struct Recipe {
  std::string name;
  std::string text;  // the recipe file as read, for the model's provenance
  std::vector<RecipeClip> clips;
  data::DatasetOptions dataset;
  model::TrainingConfig training;
  float feedback_noise = 0.05f;  // generation defaults, stored in the model's hyper-parameters
  int gibbs_steps = 3;
  float feedback_sampling = 0;
  float control_prior = 0;
  float transition_halflife_s = 0;
};

struct RecipeOptions {
  // Relative clip paths resolve against this directory when set, else the recipe file's directory.
  std::string data_root;
  // Fail when a clip's skeleton or motion file does not exist.
  bool require_files = true;
};

// Parses recipe text. Every error is INVALID_ARGUMENT "filename:line:column: message" (syntax,
// unknown field, bad value or range, no clips, missing file); `filename` is also the base for
// relative paths when options.data_root is empty.
absl::StatusOr<Recipe> ParseRecipe(std::string_view text, const std::string& filename,
                                   const RecipeOptions& options = {});

// Reads `path` (NOT_FOUND if missing) and parses it.
absl::StatusOr<Recipe> ReadRecipeFile(const std::string& path, const RecipeOptions& options = {});

// The hyper-parameters of `recipe` as name -> text, to record in a model.
std::map<std::string, std::string> RecipeHyperParameters(const Recipe& recipe);

}  // namespace tdbn::io

#endif  // TDBN_CORE_IO_RECIPE_H_
