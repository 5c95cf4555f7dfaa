#include "tools/experiments/report.h"

#include <cmath>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace tdbn::experiments {
namespace {

std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  return absl::StrFormat("%.6g", v);
}

std::string Status(const CheckResult& c) {
  if (!c.error.empty()) return "ERROR";
  if (!c.gated()) return "INFO";
  return c.passed ? "PASS" : "FAIL";
}

}  // namespace

void Judge(CheckResult* c) {
  if (!c->error.empty() || std::isnan(c->value)) {
    c->passed = false;
  } else if (c->comparison == ">=") {
    c->passed = c->value >= c->threshold;
  } else if (c->comparison == "<=") {
    c->passed = c->value <= c->threshold;
  } else if (c->comparison == ">") {
    c->passed = c->value > c->threshold;
  } else if (c->comparison == "<") {
    c->passed = c->value < c->threshold;
  } else {
    c->passed = true;  // informational
  }
  for (const auto& [what, ok] : c->conditions) c->passed = c->passed && ok;
}

std::string FormatTable(const std::vector<CheckResult>& checks) {
  std::string out = absl::StrFormat("%-22s %-48s %12s %12s  %s\n", "check", "measure", "measured",
                                    "threshold", "result");
  for (const CheckResult& c : checks) {
    const std::string threshold =
        c.gated() ? absl::StrCat(c.comparison, " ", absl::StrFormat("%.4g", c.threshold)) : "-";
    std::string measure = c.measure.size() > 48 ? c.measure.substr(0, 45) + "..." : c.measure;
    absl::StrAppendFormat(&out, "%-22s %-48s %12.4g %12s  %s\n", c.name, measure, c.value,
                          threshold, Status(c));
    if (!c.error.empty()) absl::StrAppend(&out, "    error: ", c.error, "\n");
    for (const auto& [what, ok] : c.conditions) {
      if (!ok) absl::StrAppend(&out, "    unmet: ", what, "\n");
    }
  }
  return out;
}

std::string JsonEscape(const std::string& s) {
  std::string out;
  for (unsigned char ch : s) {
    switch (ch) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\r':
        out += "\\r";
        break;
      default:
        if (ch < 0x20) {
          out += absl::StrFormat("\\u%04x", ch);
        } else {
          out += static_cast<char>(ch);
        }
    }
  }
  return out;
}

std::string SummaryJson(const std::vector<CheckResult>& checks, const std::string& model_path,
                        bool quick, unsigned long long seed,
                        const std::vector<std::pair<std::string, double>>& generation) {
  bool all = true;
  for (const CheckResult& c : checks) all = all && c.passed;
  std::string out = absl::StrCat("{\n  \"model\": \"", JsonEscape(model_path),
                                 "\",\n  \"quick\": ", quick ? "true" : "false",
                                 ",\n  \"seed\": ", seed, ",\n  \"generation\": {");
  for (size_t i = 0; i < generation.size(); ++i) {
    absl::StrAppend(&out, i ? ", " : "", "\"", JsonEscape(generation[i].first),
                    "\": ", JsonNumber(generation[i].second));
  }
  absl::StrAppend(&out, "},\n  \"passed\": ", all ? "true" : "false", ",\n  \"checks\": [");
  for (size_t i = 0; i < checks.size(); ++i) {
    const CheckResult& c = checks[i];
    absl::StrAppend(&out, i ? "," : "", "\n    {\"name\": \"", JsonEscape(c.name),
                    "\", \"measure\": \"", JsonEscape(c.measure),
                    "\", \"value\": ", JsonNumber(c.value), ", \"comparison\": \"",
                    JsonEscape(c.comparison),
                    "\", \"threshold\": ", c.gated() ? JsonNumber(c.threshold) : "null",
                    ", \"result\": \"", Status(c), "\", \"passed\": ", c.passed ? "true" : "false",
                    ", \"picture\": \"", JsonEscape(c.picture), "\"");
    if (!c.more_pictures.empty()) {
      absl::StrAppend(&out, ", \"more_pictures\": [");
      for (size_t j = 0; j < c.more_pictures.size(); ++j) {
        absl::StrAppend(&out, j ? ", " : "", "\"", JsonEscape(c.more_pictures[j]), "\"");
      }
      absl::StrAppend(&out, "]");
    }
    if (!c.error.empty()) absl::StrAppend(&out, ", \"error\": \"", JsonEscape(c.error), "\"");
    absl::StrAppend(&out, ", \"conditions\": {");
    for (size_t j = 0; j < c.conditions.size(); ++j) {
      absl::StrAppend(&out, j ? ", " : "", "\"", JsonEscape(c.conditions[j].first),
                      "\": ", c.conditions[j].second ? "true" : "false");
    }
    absl::StrAppend(&out, "}, \"details\": {");
    for (size_t j = 0; j < c.details.size(); ++j) {
      absl::StrAppend(&out, j ? ", " : "", "\"", JsonEscape(c.details[j].first),
                      "\": ", JsonNumber(c.details[j].second));
    }
    absl::StrAppend(&out, "}}");
  }
  absl::StrAppend(&out, "\n  ]\n}\n");
  return out;
}

}  // namespace tdbn::experiments
