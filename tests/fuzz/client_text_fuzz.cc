// libFuzzer: the client's text parsers (what users type: --control schedules, interactive steering
// commands, durations). Beyond not crashing: a parsed spec reads back from its own ToString as the
// same spec, a parsed schedule is finite, non-negative and strictly increasing, and a duration is
// finite and non-negative.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "absl/strings/string_view.h"
#include "client/command.h"
#include "client/control_spec.h"
#include "tests/fuzz/fuzz_util.h"

namespace {

using tdbn::client::ControlSpec;

[[noreturn]] void Broken(const char* what, absl::string_view input) {
  std::fprintf(stderr, "%s for input '%.*s'\n", what, static_cast<int>(input.size()), input.data());
  std::abort();
}

void CheckSpec(const ControlSpec& spec, absl::string_view input) {
  const std::string text = spec.ToString();
  absl::StatusOr<ControlSpec> again = tdbn::client::ParseControlSpec(text);
  if (!again.ok() || !(*again == spec)) Broken("ToString does not read back", input);
  static const std::vector<std::string> kControls = {"walk", "run", "bend"};
  tdbn::fuzz::CheckRejection(tdbn::client::CheckControlNames(spec, kControls));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const absl::string_view text(reinterpret_cast<const char*>(data), size);

  absl::StatusOr<ControlSpec> spec = tdbn::client::ParseControlSpec(text);
  tdbn::fuzz::CheckRejection(spec.status());
  if (spec.ok()) CheckSpec(*spec, text);

  auto schedule = tdbn::client::ParseControlSchedule(text);
  tdbn::fuzz::CheckRejection(schedule.status());
  if (schedule.ok()) {
    double previous = -1;
    for (const tdbn::client::ScheduledControl& entry : *schedule) {
      if (!std::isfinite(entry.at_seconds) || entry.at_seconds < 0 ||
          entry.at_seconds <= previous) {
        Broken("schedule times not finite, >= 0 and increasing", text);
      }
      previous = entry.at_seconds;
      CheckSpec(entry.control, text);
      if (tdbn::client::ControlAt(*schedule, entry.at_seconds) != &entry) {
        Broken("ControlAt misses the entry starting at its own time", text);
      }
    }
  }

  absl::StatusOr<double> seconds = tdbn::client::ParseSeconds(text);
  tdbn::fuzz::CheckRejection(seconds.status());
  if (seconds.ok() && !(std::isfinite(*seconds) && *seconds >= 0)) {
    Broken("duration not finite and >= 0", text);
  }

  absl::StatusOr<tdbn::client::Command> command = tdbn::client::ParseCommand(text);
  tdbn::fuzz::CheckRejection(command.status());
  if (command.ok() && command->kind == tdbn::client::Command::Kind::kControl) {
    CheckSpec(command->control, text);
  }
  return 0;
}
