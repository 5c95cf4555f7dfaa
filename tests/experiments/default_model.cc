#include "tests/experiments/default_model.h"

#include <cstdlib>
#include <string>
#include <system_error>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace tdbn::testing {
namespace {

namespace fs = std::filesystem;

absl::StatusOr<fs::path> EnvDir(const char* name) {
  const char* value = std::getenv(name);
  if (value == nullptr || *value == '\0') {
    return absl::FailedPreconditionError(absl::StrCat(name, " is not set; run through ctest"));
  }
  return fs::path(value);
}

bool Newer(const fs::path& a, const fs::path& b) {
  std::error_code ec;
  const auto ta = fs::last_write_time(a, ec);
  if (ec) return false;
  const auto tb = fs::last_write_time(b, ec);
  return !ec && ta > tb;
}

}  // namespace

absl::StatusOr<fs::path> SourceDir() { return EnvDir("TDBN_SOURCE_DIR"); }
absl::StatusOr<fs::path> BinaryDir() { return EnvDir("TDBN_BINARY_DIR"); }

absl::StatusOr<fs::path> DefaultModelPath() {
  absl::StatusOr<fs::path> source = SourceDir(), binary = BinaryDir();
  if (!source.ok()) return source.status();
  if (!binary.ok()) return binary.status();
  const fs::path recipe = *source / "models" / "default.recipe";
  const fs::path cache = *binary / "experiments_cache";
  const fs::path model = cache / "default.tdbn";
  std::error_code ec;
  fs::create_directories(cache, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", cache.string()));
  if (fs::exists(model) && !Newer(recipe, model) && !Newer(TDBN_TRAIN_BIN, model)) return model;
  const fs::path log = cache / "train.log";
  const std::string train =
      absl::StrCat(TDBN_TRAIN_BIN, " --recipe '", recipe.string(), "' --out '", model.string(),
                   "' > '", log.string(), "' 2>&1");
  if (std::system(train.c_str()) != 0) {
    return absl::InternalError(
        absl::StrCat("training the default model failed; see ", log.string()));
  }
  return model;
}

}  // namespace tdbn::testing
