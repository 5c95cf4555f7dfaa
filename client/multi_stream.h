// MultiStream: several sessions over one StreamMotion call (attach_many), for game servers that
// host many characters: one message per tick carries every session's frames. Frames reach a
// callback per session slot; steering names the slot.
//
// Contract
// - Slots are the indices of the session ids given to MotionClient::StreamMany. Each slot's
//   frames arrive in index order; StreamCounters per slot count gaps and repeats like MotionStream.
// - Reconnection as MotionStream's: when the call breaks with a transient error (UNAVAILABLE, or
//   a reset reported as INTERNAL/UNKNOWN), the sessions are attached again after a backoff
//   (ClientOptions' reconnect settings; 0 attempts = none), each from the frame after the last it
//   delivered, so no frame is lost or repeated (within the server's resumable window). The new call
//   carries the same steering ids, so it also takes the sessions back from a call the server still
//   holds open (a path that died silently), and steering not yet acknowledged is sent again and
//   applied once (Ack.duplicate). A session that ended (on_session_ended) is not attached again;
//   one that ended while the connection was down (closed, evicted: the re-attach finds it gone) is
//   reported by on_session_ended with NOT_FOUND and the others are attached without it.
//   counters()[slot].reconnects counts the re-attaches. Once every session has ended the stream
//   ends OK.
// - Without reconnection, or after giving up, the stream ends with the error; a new StreamMany of
//   the same sessions with ResumeOptions() goes on where each session stopped (if it fails
//   UNAVAILABLE too, because the channel is still dropping the dead connection, resume again with
//   its ResumeOptions()). That path does not resend steering; it carries each slot's steering
//   sequence on, so that the server, which ignores a sequence it has seen under a steering id,
//   applies the new stream's.
// - Steering (SetControl, Perturb, Pause, Resume) is thread-safe and never blocks on the network;
//   what queues while a write is in flight goes as one steer_many message, in order (steering every
//   session at once costs one message, not one per session). Steering a session that has ended is
//   FAILED_PRECONDITION at the call, not the end of the stream; more than 16 x
//   client::kMaxUnackedSteering messages waiting for their acks is RESOURCE_EXHAUSTED (the server
//   stops reading a stream whose acks nobody reads).
// - REALTIME lateness is measured against the schedule the server reports
//   (Attached.first_frame_due_unix_ns, exact on the server's machine), or else from when the
//   attach was sent (so it errs late, never early). A re-attach, or a Resume, starts the slot's
//   schedule again where the server does.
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
#include "client/task_timer.h"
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
  // one call at a time. Required. Keep it short; never Finish() or destroy the stream from it.
  std::function<void(uint32_t slot, const ReceivedFrame&)> on_frame;
  // A session ended on the server (closed, evicted); the others go on. Optional. Called like
  // on_frame (or, for a session found gone at a re-attach, on the client's timer thread).
  std::function<void(uint32_t slot, const absl::Status&)> on_session_ended;
  // Per slot (empty, or one entry per session): Attach.steering_id; a missing or 0 entry gets a
  // random one. ResumeOptions() carries them to the next call.
  std::vector<uint64_t> steering_ids;
  // Per slot (empty, or one entry per session): the first steering sequence (missing or 0 = 1).
  // A steering id used before needs sequences past its last: the server acks what it has seen as
  // a duplicate and does not apply it. ResumeOptions() carries them on.
  std::vector<uint64_t> first_sequences;
};

class MultiStream;
namespace internal {
// What a MotionClient lends its streams: the stub and call metadata, and a thread to wait on.
struct MultiStreamHost {
  std::shared_ptr<void> keep_alive;  // owns the stub and the timer
  v1::MotionService::Stub* stub = nullptr;
  std::function<void(grpc::ClientContext*)> prepare;  // adds the call's metadata
  client::TaskTimer* timer = nullptr;  // runs the re-attaches (a thread that may block briefly)
  int max_reconnect_attempts = 0;
  absl::Duration initial_backoff, max_backoff;
};
// Starts the stream (MotionClient::StreamMany's implementation); the options are checked.
std::unique_ptr<MultiStream> StartMultiStream(MultiStreamHost host,
                                              const std::vector<std::string>& session_ids,
                                              MultiStreamOptions options);
}  // namespace internal

class MultiStream {
 public:
  ~MultiStream();  // Finish()es
  MultiStream(const MultiStream&) = delete;
  MultiStream& operator=(const MultiStream&) = delete;

  // INVALID_ARGUMENT for a slot out of range, a control without a kind, an unspecified part or a
  // negative `at_frame`; FAILED_PRECONDITION once the stream or the slot's session has ended;
  // RESOURCE_EXHAUSTED with too much unacknowledged (above); otherwise queued for the server
  // (errors there end the stream, naming the field). With `at_frame` the change is scheduled for
  // that frame of the slot's session (StreamMotionRequest.at_frame): OUT_OF_RANGE from the server
  // if that frame is already made.
  absl::Status SetControl(uint32_t slot, const v1::Control& control,
                          std::optional<int64_t> at_frame = std::nullopt);
  absl::Status Perturb(uint32_t slot, v1::BodyPart part, int delay_frames, int duration_frames,
                       std::optional<int64_t> at_frame = std::nullopt);
  absl::Status Pause(uint32_t slot);
  absl::Status Resume(uint32_t slot);

  // Ends the stream (if still running) and waits until it has and gRPC is done with it: OK when
  // ended by Finish() or max_frames_per_session, the error otherwise.
  absl::Status Finish();
  // Waits for the stream to end by itself up to `timeout`; true if it has.
  bool WaitDone(absl::Duration timeout);

  std::vector<StreamCounters> counters() const;  // one per slot
  // One Attached per slot once the first call's reply is in (empty before); a re-attach updates
  // those of the sessions it attached.
  v1::AttachedMany attached() const;
  // This stream's options for a new StreamMany of the same sessions that resumes them: from_frames
  // where each stopped (the first frame attached when none was delivered), the same steering ids
  // and callbacks; max_frames_per_session counts afresh.
  MultiStreamOptions ResumeOptions() const;
  int num_sessions() const;

  struct State;  // shared by the stream and its calls
  class Call;    // one StreamMotion call (the gRPC reactor); a new one per re-attach

 private:
  friend std::unique_ptr<MultiStream> internal::StartMultiStream(
      internal::MultiStreamHost host, const std::vector<std::string>& session_ids,
      MultiStreamOptions options);
  explicit MultiStream(std::shared_ptr<State> state) : state_(std::move(state)) {}
  std::shared_ptr<State> state_;
};

}  // namespace tdbn

#endif  // TDBN_CLIENT_MULTI_STREAM_H_
