#include "client/command.h"

#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/model/perturb_limits.h"

namespace tdbn::client {
namespace {

constexpr const char* kParts[] = {"trunk", "left_arm", "right_arm", "left_leg", "right_leg"};

bool IsPart(absl::string_view name) {
  for (const char* p : kParts) {
    if (name == p) return true;
  }
  return false;
}

absl::StatusOr<int> ParseFrames(absl::string_view text, absl::string_view what, int min, int max) {
  int value = 0;
  if (!absl::SimpleAtoi(text, &value) || value < min || value > max) {
    return absl::InvalidArgumentError(
        absl::StrCat("bad ", what, " '", text, "': expected frames in [", min, ", ", max, "]"));
  }
  return value;
}

}  // namespace

const char* CommandHelp() {
  return "commands: NAME (e.g. walk, run, bend) | gait G | mix A=W,B=W | perturb PART [DELAY "
         "[DURATION]] | pause | resume | quit | help";
}

absl::StatusOr<Command> ParseCommand(absl::string_view line) {
  line = absl::StripAsciiWhitespace(line);
  Command command;
  if (line.empty() || line[0] == '#') return command;
  std::vector<absl::string_view> words = absl::StrSplit(line, ' ', absl::SkipWhitespace());
  std::string verb = absl::AsciiStrToLower(words[0]);
  auto no_arguments = [&](Command::Kind kind) -> absl::StatusOr<Command> {
    if (words.size() != 1) {
      return absl::InvalidArgumentError(absl::StrCat("'", verb, "' takes no arguments"));
    }
    command.kind = kind;
    return command;
  };
  if (verb == "pause") return no_arguments(Command::Kind::kPause);
  if (verb == "resume") return no_arguments(Command::Kind::kResume);
  if (verb == "quit" || verb == "exit" || verb == "q") return no_arguments(Command::Kind::kQuit);
  if (verb == "help" || verb == "?") return no_arguments(Command::Kind::kHelp);
  if (verb == "perturb") {
    if (words.size() < 2 || words.size() > 4) {
      return absl::InvalidArgumentError("usage: perturb PART [DELAY_FRAMES [DURATION_FRAMES]]");
    }
    std::string part = absl::AsciiStrToLower(words[1]);
    if (!IsPart(part)) {
      return absl::InvalidArgumentError(
          absl::StrCat("unknown body part '", words[1],
                       "': one of trunk, left_arm, right_arm, left_leg, "
                       "right_leg"));
    }
    command.kind = Command::Kind::kPerturb;
    command.part = part;
    if (words.size() >= 3) {
      absl::StatusOr<int> delay = ParseFrames(words[2], "delay", model::kMinPerturbDelayFrames,
                                              model::kMaxPerturbDelayFrames);
      if (!delay.ok()) return delay.status();
      command.delay_frames = *delay;
    }
    if (words.size() == 4) {
      absl::StatusOr<int> duration = ParseFrames(
          words[3], "duration", model::kMinPerturbDurationFrames, model::kMaxPerturbDurationFrames);
      if (!duration.ok()) return duration.status();
      command.duration_frames = *duration;
    }
    return command;
  }
  absl::string_view spec = line;
  if (verb == "gait" && words.size() == 1) {
    return absl::InvalidArgumentError("usage: gait G (G in [0, 1]: 0 = walk, 1 = run)");
  }
  if (verb == "mix") {
    if (words.size() < 2) return absl::InvalidArgumentError("usage: mix NAME=W,NAME=W");
    spec = absl::StripAsciiWhitespace(line.substr(3));
    if (spec.find('=') == absl::string_view::npos) {
      return absl::InvalidArgumentError("usage: mix NAME=W,NAME=W");
    }
  } else if (verb == "control" || verb == "set") {
    if (words.size() < 2) return absl::InvalidArgumentError("usage: control SPEC");
    spec = absl::StripAsciiWhitespace(line.substr(words[0].size()));
  } else if (verb != "gait" && words.size() > 1 && line.find('=') == absl::string_view::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown command '", line, "'. ", CommandHelp()));
  }
  absl::StatusOr<ControlSpec> control = ParseControlSpec(spec);
  if (!control.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat(control.status().message(), ". ", CommandHelp()));
  }
  command.kind = Command::Kind::kControl;
  command.control = std::move(*control);
  return command;
}

}  // namespace tdbn::client
