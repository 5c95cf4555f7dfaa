// The paper's experiments (Sukhbaatar et al. 2011, §4) run against a trained model: each produces
// a measured figure, a threshold, and a picture. See docs/experiments/README.md for the measures.
#ifndef TDBN_TOOLS_EXPERIMENTS_EXPERIMENTS_H_
#define TDBN_TOOLS_EXPERIMENTS_EXPERIMENTS_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/model/generator.h"
#include "core/model/model.h"
#include "tools/experiments/report.h"

namespace tdbn::experiments {

struct Options {
  std::string out_dir;
  std::string data_dir = "data/cmu";  // real clips: subject 35 (training), 02 and 16 (held out)
  bool quick = false;                 // fewer and shorter runs, for CI
  uint64_t seed = 1;
  float feedback_noise = -1;         // >= 0: overrides the model's generation.feedback_noise
  float feedback_sampling = -1;      // >= 0: overrides the model's generation.feedback_sampling
  float control_prior = -1;          // >= 0: overrides the model's generation.control_prior
  int gibbs_steps = -1;              // >= 1: overrides the model's generation.gibbs_steps
  float transition_halflife_s = -1;  // >= 0: overrides generation.transition_halflife_s
  std::string terminal;              // gnuplot terminal; "" = write scripts only
};

// Runs every experiment; never fails as a whole (a check that cannot run carries an error).
std::vector<CheckResult> RunAll(std::shared_ptr<const model::Model> model, const Options& options);

// The generation settings every experiment runs with: the model's own (its recipe's `generation`
// block, as the server uses them) with the options' overrides. The seed is set per run.
model::GeneratorOptions SuiteGeneratorOptions(const model::Model& model, const Options& options);

}  // namespace tdbn::experiments

#endif  // TDBN_TOOLS_EXPERIMENTS_EXPERIMENTS_H_
