// Behaviour: the default recipe's model shows the paper's results. Trains the model with
// tdbn-train (cached in the build dir, see default_model.h) and runs
// `tdbn-experiments --quick`. Every check must run; the checks the default model passes must keep
// passing. The checks it does not pass yet are listed in kKnownFailures with the reason
// (docs/experiments/README.md has the figures); the test says so when one of them starts passing.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "core/util/file.h"
#include "tests/experiments/default_model.h"

namespace {

namespace fs = std::filesystem;

// The six checks and whether the default model is known to fail them (docs/experiments/README.md).
struct Expectation {
  const char* name;
  const char* known_failure;  // nullptr: must pass
};
constexpr Expectation kChecks[] = {
    {"1_limit_cycle", nullptr},
    {"2_leg_sync", nullptr},
    // Passes with the recipe's 0.2 s transition blend; the unblended model snaps the elbows ~97
    // deg in the switch frame (summary.json: unblended_max_joint_jump_deg).
    {"3_gait_transition", nullptr},
    {"4_hysteresis", nullptr},
    {"5_stochastic_paths", nullptr},
    {"6_bend_interruption",
     "the bend from walking is deep, held and left for running, but quicker than the training "
     "bend's: switched to run after 0.4 s it is already at ~0.9 of the training bend's depth"},
};

// The JSON object of check `name` in summary.json (up to the next check), or "".
std::string CheckObject(const std::string& json, const std::string& name) {
  const size_t at = json.find("{\"name\": \"" + name + "\"");
  if (at == std::string::npos) return "";
  const size_t end = json.find("{\"name\": ", at + 1);
  return json.substr(at, end == std::string::npos ? std::string::npos : end - at);
}

TEST(ExperimentsBehaviourTest, DefaultModelPassesEveryQuickCheck) {
  absl::StatusOr<fs::path> model = tdbn::testing::DefaultModelPath();
  ASSERT_TRUE(model.ok()) << model.status();
  const fs::path source = *tdbn::testing::SourceDir();
  const fs::path cache = model->parent_path();
  const fs::path out = cache / "quick";
  const fs::path log = cache / "experiments.log";
  const std::string run = std::string(TDBN_EXPERIMENTS_BIN) + " --quick --model '" +
                          model->string() + "' --out '" + out.string() + "' --data '" +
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
