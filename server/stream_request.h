// Checks of StreamMotion's messages that need no session (the attach or attach_many that opens a
// stream, the steering messages after it): the stream reactor runs them before touching any
// session, and the request fuzzer runs them too.
#ifndef TDBN_SERVER_STREAM_REQUEST_H_
#define TDBN_SERVER_STREAM_REQUEST_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "tdbn/v1/motion_service.pb.h"

namespace tdbn::server {

// Sessions one attach_many may name.
inline constexpr int kMaxSessionsPerStream = 4096;

// INVALID_ARGUMENT naming the field ("attach.pacing", "attach_many.sessions[3].session_id", ...)
// unless `request` is an attach or an attach_many of 1..kMaxSessionsPerStream distinct sessions,
// each with a session id, a known pacing and from_frame >= 0 if set.
absl::Status ValidateAttachMessage(const v1::StreamMotionRequest& request);

// Requests one steer_many may hold.
inline constexpr int kMaxSteeringPerMessage = 16384;

// The steering requests a message after the attach stands for, in order, into `out` (cleared):
// the message itself if it is a set_control, perturb, pause or resume; its requests if it is a
// steer_many of 1..kMaxSteeringPerMessage of those with slot and sequence 0 on the steer_many
// itself. An attach (or attach_many) is FAILED_PRECONDITION, anything else INVALID_ARGUMENT naming
// the field. Pointers into `request`.
absl::Status SteeringRequests(const v1::StreamMotionRequest& request,
                              std::vector<const v1::StreamMotionRequest*>* out);

// The field prefix of steering request `index` of `request` in error messages: "" for a single
// steering message, "steer_many.requests[3]." in a steer_many.
std::string SteeringField(const v1::StreamMotionRequest& request, int index);

// `status` of steering request `index` with its message prefixed by SteeringField: a message that
// names a field ("set_control.named: ...") then names it within the steer_many. Built only on
// failure, so a request that applies costs no string.
absl::Status WithSteeringField(const v1::StreamMotionRequest& request, int index,
                               absl::Status status);

// The frame a change is scheduled for (`at_frame` of a StreamMotionRequest or an
// UpdateControlRequest), or nullopt when it applies from the next generated frame.
template <class Request>
std::optional<int64_t> AtFrame(const Request& request) {
  if (!request.has_at_frame()) return std::nullopt;
  return request.at_frame();
}

}  // namespace tdbn::server

#endif  // TDBN_SERVER_STREAM_REQUEST_H_
