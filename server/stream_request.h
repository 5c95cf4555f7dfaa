// Checks of StreamMotion's first message (attach or attach_many) that need no session: the
// stream reactor runs them before touching any session, and the request fuzzer runs them too.
#ifndef TDBN_SERVER_STREAM_REQUEST_H_
#define TDBN_SERVER_STREAM_REQUEST_H_

#include "absl/status/status.h"
#include "tdbn/v1/motion_service.pb.h"

namespace tdbn::server {

// Sessions one attach_many may name.
inline constexpr int kMaxSessionsPerStream = 4096;

// INVALID_ARGUMENT naming the field ("attach.pacing", "attach_many.sessions[3].session_id", ...)
// unless `request` is an attach or an attach_many of 1..kMaxSessionsPerStream distinct sessions,
// each with a session id, a known pacing and from_frame >= 0 if set.
absl::Status ValidateAttachMessage(const v1::StreamMotionRequest& request);

}  // namespace tdbn::server

#endif  // TDBN_SERVER_STREAM_REQUEST_H_
