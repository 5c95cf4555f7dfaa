// libFuzzer: ParseRecipe on arbitrary protobuf text (clip files not required to exist).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/io/recipe.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  tdbn::io::RecipeOptions options;
  options.data_root = "/nonexistent";
  options.require_files = false;
  auto recipe = tdbn::io::ParseRecipe(text, "fuzz.recipe", options);
  tdbn::fuzz::CheckRejection(recipe.status());
  if (recipe.ok()) tdbn::io::RecipeHyperParameters(*recipe);
  return 0;
}
