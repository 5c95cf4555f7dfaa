// tdbn-experiments: runs the paper's experiments (§4) on a trained model, prints one row per check,
// writes DIR/summary.json and one picture per experiment, and exits non-zero if any check fails.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "absl/flags/flag.h"
#include "absl/flags/usage.h"
#include "absl/strings/str_format.h"
#include "core/io/model_file.h"
#include "core/util/file.h"
#include "tools/cli/usage.h"
#include "tools/experiments/experiments.h"
#include "tools/experiments/plot.h"
#include "tools/experiments/report.h"

ABSL_FLAG(std::string, model, "", "trained model file (.tdbn)");
ABSL_FLAG(std::string, out, "", "output directory for summary.json and the pictures");
ABSL_FLAG(std::string, data, "data/cmu", "directory of the CMU clips (held-out quality figures)");
ABSL_FLAG(bool, quick, false, "fewer and shorter runs (for CI)");
ABSL_FLAG(uint64_t, seed, 1, "base seed of every generator");
ABSL_FLAG(double, feedback_noise, -1,
          "sigma of the noise on fed-back codes; negative = the model's recipe value");
ABSL_FLAG(double, feedback_sampling, -1,
          "fraction of a Bernoulli sample in fed-back codes; negative = the model's recipe value");
ABSL_FLAG(double, control_prior, -1,
          "strength of the request as a prior on an inferred control layer (0 = clamped); "
          "negative = the model's recipe value");
ABSL_FLAG(int32_t, gibbs_steps, -1, "Gibbs steps per frame; below 1 = the model's recipe value");
ABSL_FLAG(double, transition_halflife, -1,
          "half-life (s) of the blend over a control change's jump (0 = the raw model); "
          "negative = the model's recipe value");
ABSL_FLAG(bool, plots, true, "render PNGs with gnuplot (scripts and data are always written)");

int main(int argc, char** argv) {
  tdbn::cli::SetUsage(
      "tdbn-experiments --model M.tdbn --out DIR [--quick] [--seed N] [--data data/cmu]");
  tdbn::cli::ParseCommandLine(argc, argv);
  const std::string model_path = absl::GetFlag(FLAGS_model);
  const std::string out_dir = absl::GetFlag(FLAGS_out);
  if (model_path.empty() || out_dir.empty()) {
    absl::FPrintF(stderr, "usage: %s\n", absl::ProgramUsageMessage());
    return 2;
  }
  auto model = tdbn::io::ReadModelFile(model_path);
  if (!model.ok()) {
    absl::FPrintF(stderr, "tdbn-experiments: %s\n", model.status().ToString());
    return 2;
  }
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) {
    absl::FPrintF(stderr, "tdbn-experiments: cannot create %s: %s\n", out_dir, ec.message());
    return 2;
  }
  tdbn::experiments::Options options;
  options.out_dir = out_dir;
  options.data_dir = absl::GetFlag(FLAGS_data);
  options.quick = absl::GetFlag(FLAGS_quick);
  options.seed = absl::GetFlag(FLAGS_seed);
  options.feedback_noise = static_cast<float>(absl::GetFlag(FLAGS_feedback_noise));
  options.feedback_sampling = static_cast<float>(absl::GetFlag(FLAGS_feedback_sampling));
  options.control_prior = static_cast<float>(absl::GetFlag(FLAGS_control_prior));
  options.gibbs_steps = absl::GetFlag(FLAGS_gibbs_steps);
  options.transition_halflife_s = static_cast<float>(absl::GetFlag(FLAGS_transition_halflife));
  if (!(options.control_prior <= 100) || options.gibbs_steps > 1000 ||
      !(options.transition_halflife_s <= 10)) {
    absl::FPrintF(stderr,
                  "tdbn-experiments: --control_prior must be at most 100, "
                  "--gibbs_steps at most 1000 and --transition_halflife at most 10\n");
    return 2;
  }
  if (absl::GetFlag(FLAGS_plots)) {
    options.terminal = tdbn::experiments::DetectTerminal();
    if (options.terminal.empty()) {
      absl::FPrintF(stderr,
                    "warning: gnuplot not found (apt-get install gnuplot-nox); writing plot "
                    "scripts only\n");
    }
  }
  const tdbn::model::GeneratorOptions generation =
      tdbn::experiments::SuiteGeneratorOptions(*model, options);
  const auto results = tdbn::experiments::RunAll(
      std::make_shared<const tdbn::model::Model>(std::move(*model)), options);
  absl::PrintF("%s", tdbn::experiments::FormatTable(results));
  const std::string summary = (std::filesystem::path(out_dir) / "summary.json").string();
  if (auto s = tdbn::util::WriteFileAtomically(
          summary, tdbn::experiments::SummaryJson(
                       results, model_path, options.quick, options.seed,
                       {{"feedback_noise", generation.feedback_noise},
                        {"feedback_sampling", generation.feedback_sampling},
                        {"gibbs_steps", generation.gibbs_steps},
                        {"control_prior", generation.control_prior},
                        {"transition_halflife_s", generation.transition_halflife_s}}));
      !s.ok()) {
    absl::FPrintF(stderr, "tdbn-experiments: %s\n", s.ToString());
    return 2;
  }
  bool all = true;
  for (const auto& r : results) all = all && r.passed;
  absl::PrintF("%s: %s\n", all ? "ALL PASSED" : "SOME CHECKS FAILED", summary);
  return all ? 0 : 1;
}
