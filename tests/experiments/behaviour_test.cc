// Behaviour: the default recipe's model shows the paper's results. Trains the model with
// tdbn-train (cached in the build dir, retrained when the recipe is newer) and runs
// `tdbn-experiments --quick`; fails if any check fails, printing the table.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/util/file.h"

namespace {

namespace fs = std::filesystem;

std::string Env(const char* name) {
  const char* v = std::getenv(name);
  return v ? v : "";
}

TEST(ExperimentsBehaviourTest, DefaultModelPassesEveryQuickCheck) {
  const fs::path source = Env("TDBN_SOURCE_DIR"), binary = Env("TDBN_BINARY_DIR");
  ASSERT_FALSE(source.empty() || binary.empty()) << "run through ctest";
  const fs::path recipe = source / "models" / "default.recipe";
  const fs::path cache = binary / "experiments_cache";
  const fs::path model = cache / "default.tdbn";
  fs::create_directories(cache);
  if (!fs::exists(model) || fs::last_write_time(model) < fs::last_write_time(recipe)) {
    const std::string train = std::string(TDBN_TRAIN_BIN) + " --recipe '" + recipe.string() +
                              "' --out '" + model.string() + "' > '" +
                              (cache / "train.log").string() + "' 2>&1";
    ASSERT_EQ(std::system(train.c_str()), 0) << "training failed; see " << cache / "train.log";
  }
  const fs::path out = cache / "quick";
  const fs::path log = cache / "experiments.log";
  const std::string run = std::string(TDBN_EXPERIMENTS_BIN) + " --quick --model '" +
                          model.string() + "' --out '" + out.string() + "' --data '" +
                          (source / "data" / "cmu").string() + "' > '" + log.string() + "' 2>&1";
  const int rc = std::system(run.c_str());
  auto table = tdbn::util::ReadFile(log.string());
  ASSERT_TRUE(table.ok());
  EXPECT_TRUE(fs::exists(out / "summary.json"));
  EXPECT_EQ(rc, 0) << *table;
}

}  // namespace
