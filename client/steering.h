// The steering messages of StreamMotion (set_control, perturb), built and checked on the client
// for MotionStream and MultiStream: a mistake is the error of the call that made it instead of
// the end of the stream.
#ifndef TDBN_CLIENT_STEERING_H_
#define TDBN_CLIENT_STEERING_H_

#include <cstdint>
#include <optional>

#include "absl/status/statusor.h"
#include "tdbn/v1/motion_service.pb.h"

namespace tdbn::client {

// INVALID_ARGUMENT if the control has no kind or `at_frame` is negative. With `at_frame` the
// change is scheduled for that frame (StreamMotionRequest.at_frame).
absl::StatusOr<v1::StreamMotionRequest> SetControlRequest(const v1::Control& control,
                                                          std::optional<int64_t> at_frame);
// INVALID_ARGUMENT if the part is unspecified or `at_frame` is negative; the frame counts are
// checked by the server (which names the field).
absl::StatusOr<v1::StreamMotionRequest> PerturbRequest(v1::BodyPart part, int delay_frames,
                                                       int duration_frames,
                                                       std::optional<int64_t> at_frame);

// A random nonzero Attach.steering_id (64 bits: two clients never pick the same).
uint64_t NewSteeringId();

// Steering sent and not yet acknowledged that a MotionStream keeps (to resend after a reconnect)
// before it refuses more, and a MultiStream sixteen times that: a server that stops reading (the
// stream is not read, so acks pile up there) would otherwise grow it without bound.
inline constexpr size_t kMaxUnackedSteering = 1 << 16;
// RESOURCE_EXHAUSTED saying why (`unacked` messages waiting).
absl::Status TooMuchUnackedSteering(size_t unacked);

}  // namespace tdbn::client

#endif  // TDBN_CLIENT_STEERING_H_
