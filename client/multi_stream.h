// MultiStream: several sessions over one StreamMotion call (attach_many), for game servers that
// host many characters: one message per tick carries every session's frames. Frames reach a
// callback per session slot; steering names the slot.
//
// Contract
// - Slots are the indices of the session ids given to MotionClient::StreamMany. Each slot's
//   frames arrive in index order; StreamCounters per slot count gaps and repeats like MotionStream.
// - No automatic reconnection (unlike MotionStream): when the call breaks, the stream ends with
//   the error. A new StreamMany of the same sessions with ResumeOptions() goes on where each
//   session stopped (counters()[slot].next_frame, within the server's resumable window) and, with
//   this stream's steering ids, takes the sessions over even while the server still thinks this
//   call open (a path that died silently); if that call fails UNAVAILABLE too (the channel was
//   still dropping the dead connection), resume again with its ResumeOptions(). Steering is not
//   resent.
// - Steering (SetControl, Perturb, Pause, Resume) is thread-safe and never blocks on the network;
//   what queues while a write is in flight goes as one steer_many message, in order (steering every
//   session at once costs one message, not one per session).
// - REALTIME lateness is measured against the schedule the server reports
//   (Attached.first_frame_due_unix_ns, exact on the server's machine), or else from when the
//   attach was sent (so it errs late, never early); Pause/Resume shift it.
#ifndef TDBN_CLIENT_MULTI_STREAM_H_
#define TDBN_CLIENT_MULTI_STREAM_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "client/motion_client.h"
#include "tdbn/v1/motion_service.grpc.pb.h"

namespace tdbn {

struct MultiStreamOptions {
  v1::Pacing pacing = v1::PACING_REALTIME;  // for every session
  uint32_t max_frames_per_chunk = 0;        // per session and message; 0 = the server's default
  // Per slot (empty, or one entry per session): the first frame to receive; unset = next.
  std::vector<std::optional<int64_t>> from_frames;
  // > 0: end the stream (status OK) once every session has delivered this many frames.
  int64_t max_frames_per_session = 0;
  // Called with every frame of every session, in index order per session, on a gRPC thread,
  // one call at a time. Required.
  std::function<void(uint32_t slot, const ReceivedFrame&)> on_frame;
  // A session ended on the server (closed, evicted); the others go on. Optional.
  std::function<void(uint32_t slot, const absl::Status&)> on_session_ended;
  // Per slot (empty, or one entry per session): Attach.steering_id; a missing or 0 entry gets a
  // random one. ResumeOptions() carries them to the next call.
  std::vector<uint64_t> steering_ids;
};

class MultiStream {
 public:
  ~MultiStream();  // Finish()es
  MultiStream(const MultiStream&) = delete;
  MultiStream& operator=(const MultiStream&) = delete;

  // INVALID_ARGUMENT for a slot out of range, a control without a kind, an unspecified part or a
  // negative `at_frame`; otherwise queued for the server (errors there end the stream, naming the
  // field). With `at_frame` the change is scheduled for that frame of the slot's session
  // (StreamMotionRequest.at_frame): OUT_OF_RANGE from the server if that frame is already made.
  absl::Status SetControl(uint32_t slot, const v1::Control& control,
                          std::optional<int64_t> at_frame = std::nullopt);
  absl::Status Perturb(uint32_t slot, v1::BodyPart part, int delay_frames, int duration_frames,
                       std::optional<int64_t> at_frame = std::nullopt);
  absl::Status Pause(uint32_t slot);
  absl::Status Resume(uint32_t slot);

  // Ends the stream (if still running) and waits until it has: OK when ended by Finish() or
  // max_frames_per_session, the error otherwise.
  absl::Status Finish();
  // Waits for the stream to end by itself up to `timeout`; true if it has.
  bool WaitDone(absl::Duration timeout);

  std::vector<StreamCounters> counters() const;  // one per slot
  v1::AttachedMany attached() const;             // empty until the server's reply
  // This stream's options for a new StreamMany of the same sessions that resumes them: from_frames
  // where each stopped (the first frame attached when none was delivered), the same steering ids
  // and callbacks; max_frames_per_session counts afresh.
  MultiStreamOptions ResumeOptions() const;
  int num_sessions() const;

  class Call;  // the gRPC reactor
  // Use MotionClient::StreamMany.
  explicit MultiStream(Call* call) : call_(call) {}

 private:
  Call* call_;  // owned: deleted by the destructor once the call is done
};

namespace internal {
// Starts the call on `stub` (MotionClient::StreamMany's implementation). `context` has been
// prepared (metadata); ownership passes to the stream.
std::unique_ptr<MultiStream> StartMultiStream(v1::MotionService::Stub* stub,
                                              std::unique_ptr<grpc::ClientContext> context,
                                              const std::vector<std::string>& session_ids,
                                              MultiStreamOptions options);
}  // namespace internal

}  // namespace tdbn

#endif  // TDBN_CLIENT_MULTI_STREAM_H_
