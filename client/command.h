// The interactive stream commands read from stdin (`run`, `gait 0.4`, `mix walk=0.7,run=0.3`,
// `perturb left_leg`, `pause`, `resume`, `quit`), parsed into values the CLI acts on.
#ifndef TDBN_CLIENT_COMMAND_H_
#define TDBN_CLIENT_COMMAND_H_

#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "client/control_spec.h"

namespace tdbn::client {

struct Command {
  enum class Kind { kNone, kControl, kPerturb, kPause, kResume, kQuit, kHelp };
  Kind kind = Kind::kNone;
  ControlSpec control;  // kControl
  std::string part;     // kPerturb: "trunk", "left_arm", "right_arm", "left_leg", "right_leg"
  // kPerturb, in the ranges the server takes (core/model/perturb_limits.h); unset = not given
  // (the CLI uses half a walking cycle and one second).
  std::optional<int> delay_frames;
  std::optional<int> duration_frames;
};

// One line of input. Blank lines and '#' comments are kNone. Anything that is not a keyword is a
// control spec ("run", "gait 0.4", "walk=0.7,run=0.3"). INVALID_ARGUMENT with a hint otherwise.
absl::StatusOr<Command> ParseCommand(absl::string_view line);

// One line per command, for `help` and error messages.
const char* CommandHelp();

}  // namespace tdbn::client

#endif  // TDBN_CLIENT_COMMAND_H_
