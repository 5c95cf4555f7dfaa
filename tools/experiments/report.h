// The experiments' results as a printed table and a machine-readable summary.json.
#ifndef TDBN_TOOLS_EXPERIMENTS_REPORT_H_
#define TDBN_TOOLS_EXPERIMENTS_REPORT_H_

#include <string>
#include <utility>
#include <vector>

namespace tdbn::experiments {

// One check: a measured figure compared with a threshold.
struct CheckResult {
  std::string name;     // "limit_cycle"
  std::string measure;  // what `value` is, with units: "fraction of walks on the loop"
  double value = 0;
  std::string comparison;  // ">=", "<=", ">" or "" (reported only, no pass/fail)
  double threshold = 0;
  bool passed = false;
  std::string picture;                     // file name of the PNG in the output dir, if any
  std::vector<std::string> more_pictures;  // further PNGs of the same experiment
  std::string error;                       // set when the check could not run (counts as a failure)
  std::vector<std::pair<std::string, double>> details;  // further figures, in order
  // Further conditions the check needs besides value vs threshold (e.g. "all four reach running").
  std::vector<std::pair<std::string, bool>> conditions;
  bool gated() const { return !comparison.empty(); }
};

// Sets `passed` from value vs threshold and every condition (false if `error` is set or value is
// NaN; an ungated check passes unless it has an error).
void Judge(CheckResult* check);

// A fixed-width table: one row per check (name, measured, threshold, PASS/FAIL/INFO).
std::string FormatTable(const std::vector<CheckResult>& checks);

// The summary as JSON: {"model": ..., "quick": ..., "seed": ..., "generation": {name: value},
// "passed": bool, "checks": [...]}; `generation` holds the generator settings the checks ran with.
// Non-finite numbers are written as null.
std::string SummaryJson(const std::vector<CheckResult>& checks, const std::string& model_path,
                        bool quick, unsigned long long seed,
                        const std::vector<std::pair<std::string, double>>& generation = {});

// Escapes a string for a JSON string literal (without the quotes).
std::string JsonEscape(const std::string& s);

}  // namespace tdbn::experiments

#endif  // TDBN_TOOLS_EXPERIMENTS_REPORT_H_
