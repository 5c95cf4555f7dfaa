#include "client/control_spec.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace tdbn::client {
namespace {

bool IsName(absl::string_view s) {
  if (s.empty() || s.size() > 64) return false;
  for (char c : s) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-') return false;
  }
  return true;
}

absl::StatusOr<float> ParseWeight(absl::string_view text, absl::string_view what) {
  float value = 0;
  if (!absl::SimpleAtof(absl::StripAsciiWhitespace(text), &value) || !std::isfinite(value)) {
    return absl::InvalidArgumentError(absl::StrCat("bad ", what, " '", text, "': not a number"));
  }
  return value;
}

absl::StatusOr<ControlSpec> ParseMix(absl::string_view text, absl::string_view separators) {
  std::vector<std::pair<std::string, float>> weights;
  for (absl::string_view term : absl::StrSplit(text, absl::ByAnyChar(separators))) {
    term = absl::StripAsciiWhitespace(term);
    std::pair<absl::string_view, absl::string_view> kv =
        absl::StrSplit(term, absl::MaxSplits('=', 1));
    absl::string_view name = absl::StripAsciiWhitespace(kv.first);
    if (!IsName(name)) {
      return absl::InvalidArgumentError(
          absl::StrCat("bad mix term '", term, "': expected NAME=WEIGHT"));
    }
    // "gait=G" is the gait parameter, so a mix term of that name would not read back as one.
    if (absl::EqualsIgnoreCase(name, "gait")) {
      return absl::InvalidArgumentError(
          absl::StrCat("bad mix term '", term, "': 'gait' is the gait parameter, not a control"));
    }
    absl::StatusOr<float> w = ParseWeight(kv.second, absl::StrCat("weight of '", name, "'"));
    if (!w.ok()) return w.status();
    // The server refuses a weight outside [0, 1] and ends the stream on it, so an interactive
    // typo ("walk=2") must be caught here, where it only costs a "?".
    if (*w < 0 || *w > 1) {
      return absl::InvalidArgumentError(
          absl::StrCat("bad weight of '", name, "': ", *w, " is outside [0, 1]"));
    }
    for (const auto& [existing, unused] : weights) {
      if (existing == name) {
        return absl::InvalidArgumentError(absl::StrCat("control '", name, "' twice in mix"));
      }
    }
    weights.emplace_back(std::string(name), *w);
  }
  return ControlSpec::Mix(std::move(weights));
}

absl::StatusOr<ControlSpec> ParseSpec(absl::string_view text, absl::string_view mix_separators) {
  text = absl::StripAsciiWhitespace(text);
  if (text.empty()) return absl::InvalidArgumentError("empty control");
  std::string lower = absl::AsciiStrToLower(text);
  absl::string_view rest = lower;
  if (absl::ConsumePrefix(&rest, "gait") && !rest.empty() && (rest[0] == '=' || rest[0] == ' ')) {
    absl::StatusOr<float> g = ParseWeight(rest.substr(1), "gait parameter");
    if (!g.ok()) return g.status();
    if (*g < 0 || *g > 1) {
      return absl::InvalidArgumentError(absl::StrCat("gait parameter ", *g, " is outside [0, 1]"));
    }
    return ControlSpec::Gait(*g);
  }
  if (absl::StrContains(text, '=')) return ParseMix(text, mix_separators);
  if (!IsName(text)) {
    return absl::InvalidArgumentError(
        absl::StrCat("bad control '", text, "': expected a name, gait=G or NAME=W+NAME=W"));
  }
  return ControlSpec::Named(std::string(text));
}

// The shortest fixed-point text that reads back as exactly `value` (0.4f -> "0.4", not
// "0.400000006"), so that ToString round-trips: "%g" kept six digits and lost the rest, and its
// exponents ("8.9e+15") hold a '+', which separates the terms of a mix.
std::string FormatWeight(float value) {
  char buffer[64];  // the longest: 39 digits of FLT_MAX, or "0." and 45 decimals of denormals
  const std::to_chars_result r =
      std::to_chars(buffer, buffer + sizeof(buffer), value, std::chars_format::fixed);
  return std::string(buffer, r.ptr);
}

}  // namespace

ControlSpec ControlSpec::Named(std::string name) {
  ControlSpec c;
  c.kind = Kind::kNamed;
  c.name = std::move(name);
  return c;
}

ControlSpec ControlSpec::Gait(float g) {
  ControlSpec c;
  c.kind = Kind::kGait;
  c.gait = g;
  return c;
}

ControlSpec ControlSpec::Mix(std::vector<std::pair<std::string, float>> weights) {
  ControlSpec c;
  c.kind = Kind::kMix;
  c.mix = std::move(weights);
  return c;
}

std::string ControlSpec::ToString() const {
  switch (kind) {
    case Kind::kNamed:
      return name;
    case Kind::kGait:
      return absl::StrCat("gait=", FormatWeight(gait));
    case Kind::kMix: {
      std::string out;
      for (const auto& [n, w] : mix) {
        absl::StrAppend(&out, out.empty() ? "" : "+", n, "=", FormatWeight(w));
      }
      return out;
    }
  }
  return "";
}

absl::StatusOr<ControlSpec> ParseControlSpec(absl::string_view text) {
  return ParseSpec(text, "+,");
}

absl::StatusOr<double> ParseSeconds(absl::string_view text) {
  text = absl::StripAsciiWhitespace(text);
  double scale = 1;
  absl::string_view number = text;
  if (absl::ConsumeSuffix(&number, "ms")) {
    scale = 1e-3;
  } else if (absl::ConsumeSuffix(&number, "s")) {
    scale = 1;
  } else if (absl::ConsumeSuffix(&number, "m")) {
    scale = 60;
  }
  double value = 0;
  if (number.empty() || !absl::SimpleAtod(number, &value) || !std::isfinite(value)) {
    return absl::InvalidArgumentError(
        absl::StrCat("bad duration '", text, "': expected e.g. 4s, 250ms or 1.5"));
  }
  if (value < 0) {
    return absl::InvalidArgumentError(absl::StrCat("bad duration '", text, "': negative"));
  }
  return value * scale;
}

absl::StatusOr<std::vector<ScheduledControl>> ParseControlSchedule(absl::string_view text) {
  std::vector<ScheduledControl> schedule;
  if (absl::StripAsciiWhitespace(text).empty()) return schedule;
  if (!absl::StrContains(text, ':')) {  // no time anywhere: one control for the whole stream
    absl::StatusOr<ControlSpec> control = ParseControlSpec(text);
    if (!control.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("'", text, "': ", control.status().message(),
                       " (a schedule's entries are TIME:CONTROL, e.g. 0s:walk,4s:run)"));
    }
    schedule.push_back({0, *std::move(control)});
    return schedule;
  }
  int position = 0;
  for (absl::string_view entry : absl::StrSplit(text, ',')) {
    ++position;
    std::pair<absl::string_view, absl::string_view> parts =
        absl::StrSplit(entry, absl::MaxSplits(':', 1));
    auto context = [&] { return absl::StrCat("schedule entry ", position, " '", entry, "': "); };
    if (!absl::StrContains(entry, ':')) {
      return absl::InvalidArgumentError(absl::StrCat(context(), "expected TIME:CONTROL"));
    }
    absl::StatusOr<double> at = ParseSeconds(parts.first);
    if (!at.ok()) return absl::InvalidArgumentError(absl::StrCat(context(), at.status().message()));
    absl::StatusOr<ControlSpec> control = ParseSpec(parts.second, "+");
    if (!control.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(context(), control.status().message()));
    }
    if (!schedule.empty() && *at <= schedule.back().at_seconds) {
      return absl::InvalidArgumentError(absl::StrCat(context(), "time does not increase (previous ",
                                                     schedule.back().at_seconds, "s)"));
    }
    schedule.push_back({*at, std::move(*control)});
  }
  return schedule;
}

absl::Status CheckControlNames(const ControlSpec& spec, const std::vector<std::string>& controls) {
  auto known = [&](const std::string& name) {
    return std::find(controls.begin(), controls.end(), name) != controls.end();
  };
  auto unknown = [&](const std::string& name) {
    return absl::InvalidArgumentError(absl::StrCat(
        "unknown control '", name, "'; the model has: ", absl::StrJoin(controls, ", ")));
  };
  switch (spec.kind) {
    case ControlSpec::Kind::kNamed:
      if (!known(spec.name)) return unknown(spec.name);
      break;
    case ControlSpec::Kind::kMix:
      for (const auto& [name, weight] : spec.mix) {
        if (!known(name)) return unknown(name);
      }
      break;
    case ControlSpec::Kind::kGait:
      if (controls.size() < 2) {
        return absl::InvalidArgumentError(
            absl::StrCat("a gait parameter mixes the model's first two controls; the model has: ",
                         controls.empty() ? "none" : absl::StrJoin(controls, ", ")));
      }
      break;
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<int64_t>> ScheduleFrames(const std::vector<ScheduledControl>& schedule,
                                                    double fps, int64_t first_frame) {
  std::vector<int64_t> frames;
  frames.reserve(schedule.size());
  // Far below INT64_MAX, so that the double -> int64 conversion and first_frame + offset are
  // exact and cannot overflow (llround of 1e300 s gave INT64_MIN); 2^53 frames at 40 fps are
  // seven million years.
  constexpr double kMaxOffset = 9007199254740992.0;  // 2^53
  for (size_t i = 0; i < schedule.size(); ++i) {
    const double offset = std::round(schedule[i].at_seconds * fps);
    if (!(offset >= 0 && offset <= kMaxOffset) ||
        first_frame > std::numeric_limits<int64_t>::max() - static_cast<int64_t>(offset)) {
      return absl::InvalidArgumentError(
          absl::StrCat("schedule entry ", i + 1, " (", schedule[i].at_seconds,
                       "s): its frame does not fit (at ", fps, " fps)"));
    }
    const int64_t frame = first_frame + static_cast<int64_t>(offset);
    // The server applies the last change scheduled for a frame, so an entry sharing its frame
    // with the next one would be dropped without a word.
    if (!frames.empty() && frame <= frames.back()) {
      return absl::InvalidArgumentError(
          absl::StrCat("schedule entries ", i, " (", schedule[i - 1].at_seconds, "s) and ", i + 1,
                       " (", schedule[i].at_seconds, "s) both land on frame ", frame, " at ", fps,
                       " fps: space them at least one frame apart"));
    }
    frames.push_back(frame);
  }
  return frames;
}

const ScheduledControl* ControlAt(const std::vector<ScheduledControl>& schedule, double t_seconds) {
  const ScheduledControl* current = nullptr;
  for (const ScheduledControl& entry : schedule) {
    if (entry.at_seconds > t_seconds) break;
    current = &entry;
  }
  return current;
}

}  // namespace tdbn::client
