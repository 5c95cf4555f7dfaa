// Client-side description of what to steer a stream to (a named control, a gait parameter or a
// weighted mix) and the text forms the CLI accepts for it: single specs and timed schedules.
#ifndef TDBN_CLIENT_CONTROL_SPEC_H_
#define TDBN_CLIENT_CONTROL_SPEC_H_

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace tdbn::client {

struct ControlSpec {
  enum class Kind { kNamed, kGait, kMix };
  Kind kind = Kind::kNamed;
  std::string name;                                // kNamed
  float gait = 0;                                  // kGait, in [0, 1]
  std::vector<std::pair<std::string, float>> mix;  // kMix, name -> weight in [0, 1]

  static ControlSpec Named(std::string name);
  static ControlSpec Gait(float g);
  static ControlSpec Mix(std::vector<std::pair<std::string, float>> weights);

  // "walk", "gait=0.4", "walk=0.7+run=0.3": the same syntax ParseControlSpec reads.
  std::string ToString() const;
  friend bool operator==(const ControlSpec&, const ControlSpec&) = default;
};

// Accepts
//   NAME                  a named control (letters, digits, '_', '-')
//   gait=G  | gait G      gait parameter G in [0, 1]
//   N1=W1+N2=W2...        a mix, weights in [0, 1] (as the server takes them); ',' also
//                         separates terms when the text is not inside a schedule
// Fails with INVALID_ARGUMENT saying what is wrong.
absl::StatusOr<ControlSpec> ParseControlSpec(absl::string_view text);

struct ScheduledControl {
  double at_seconds = 0;  // stream time from which `control` applies
  ControlSpec control;
  friend bool operator==(const ScheduledControl&, const ScheduledControl&) = default;
};

// "0s:walk,4s:run,8s:bend" (also "500ms:...", "1.5:..." = seconds, "6s:gait=0.5",
// "9s:walk=0.5+run=0.5"). Times must be finite, >= 0 and strictly increasing. An empty text is an
// empty schedule; a text with no ':' is one control from 0 s on ("run", "walk=0.5,run=0.5").
absl::StatusOr<std::vector<ScheduledControl>> ParseControlSchedule(absl::string_view text);

// The frame each entry of `schedule` applies from, for a model at `fps` whose stream starts at
// `first_frame`: first_frame + round(at_seconds x fps). INVALID_ARGUMENT naming the entries when
// two land on the same frame (the first would never show), or when a frame does not fit in an
// int64.
absl::StatusOr<std::vector<int64_t>> ScheduleFrames(const std::vector<ScheduledControl>& schedule,
                                                    double fps, int64_t first_frame);

// The schedule entry in force at `t_seconds` (the last with at_seconds <= t), or nullptr before
// the first entry.
const ScheduledControl* ControlAt(const std::vector<ScheduledControl>& schedule, double t_seconds);

// OK if the model whose named controls are `controls` (in the model's order) accepts `spec`: every
// name it uses is one of them, and a gait parameter has the two controls it mixes (the first
// two). INVALID_ARGUMENT naming the unknown control and listing the model's otherwise, so that a
// tool can refuse a typo before sending it (the server would end the stream on it).
absl::Status CheckControlNames(const ControlSpec& spec, const std::vector<std::string>& controls);

// Parses a duration: "2s", "250ms", "1.5" (seconds), "1m". INVALID_ARGUMENT on junk or < 0.
absl::StatusOr<double> ParseSeconds(absl::string_view text);

}  // namespace tdbn::client

#endif  // TDBN_CLIENT_CONTROL_SPEC_H_
