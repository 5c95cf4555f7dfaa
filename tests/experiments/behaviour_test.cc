// Behaviour: the default recipe's model shows the paper's results. Trains the model with
// tdbn-train (cached in the build dir, retrained when the recipe is newer) and runs
// `tdbn-experiments --quick`. Every check must run; the checks the default model passes must keep
// passing. The checks it does not pass yet are listed in kKnownFailures with the reason
// (docs/experiments/README.md has the figures); the test says so when one of them starts passing.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/util/file.h"

namespace {

namespace fs = std::filesystem;

// The six checks and whether the default model is known to fail them (docs/experiments/README.md).
struct Expectation {
  const char* name;
  const char* known_failure;  // nullptr: must pass
};
constexpr Expectation kChecks[] = {
    {"1_limit_cycle", "the generated walk is not one clean loop: most noisy starts stay off it"},
    {"2_leg_sync", "legs re-lock, but the replay does not shift their phase (check is vacuous)"},
    {"3_gait_transition",
     "legs run within 20 frames, but the run control's bias snaps the elbows ~80 deg in one step"},
    {"4_hysteresis", nullptr},
    {"5_stochastic_paths", nullptr},
    {"6_bend_interruption",
     "the bend control holds a swaying stand (never half way to the deep bend) that the run "
     "control often cannot leave"},
};

// The JSON object of check `name` in summary.json (up to the next check), or "".
std::string CheckObject(const std::string& json, const std::string& name) {
  const size_t at = json.find("{\"name\": \"" + name + "\"");
  if (at == std::string::npos) return "";
  const size_t end = json.find("{\"name\": ", at + 1);
  return json.substr(at, end == std::string::npos ? std::string::npos : end - at);
}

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
  auto summary = tdbn::util::ReadFile((out / "summary.json").string());
  ASSERT_TRUE(summary.ok()) << *table;
  int known_failing = 0;
  for (const Expectation& check : kChecks) {
    const std::string object = CheckObject(*summary, check.name);
    ASSERT_FALSE(object.empty()) << check.name << " missing from summary.json\n" << *table;
    EXPECT_EQ(object.find("\"error\":"), std::string::npos) << check.name << " did not run\n"
                                                            << *table;
    const bool passed = object.find("\"passed\": true") != std::string::npos;
    if (check.known_failure == nullptr) {
      EXPECT_TRUE(passed) << check.name << " no longer passes\n" << *table;
    } else if (passed) {
      std::printf("note: %s now passes (known failure: %s); update kChecks and the README\n",
                  check.name, check.known_failure);
    } else {
      ++known_failing;
    }
  }
  // tdbn-experiments exits non-zero exactly when some check fails.
  EXPECT_EQ(rc == 0, known_failing == 0) << *table;
}

}  // namespace
