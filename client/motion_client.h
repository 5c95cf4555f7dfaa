// MotionClient: the C++ client of tdbn.v1.MotionService. Unary calls (models, sessions, stats,
// health) with a deadline each, and MotionStream: a resumable frame stream that survives transient
// failures without losing or repeating a frame, and that can be steered from any thread.
//
// Contract
// - Every unary call has the deadline ClientOptions::rpc_timeout. Errors are absl::Status with the
//   gRPC code carried over one to one (UNAVAILABLE stays UNAVAILABLE, DEADLINE_EXCEEDED stays...),
//   the message prefixed with the method name.
// - Auth: with a token, every call carries `authorization: Bearer <token>`. With tls_ca_file, the
//   channel is TLS and verifies the server against that CA bundle; otherwise it is plaintext.
// - MotionStream delivers frames with strictly contiguous indices starting at Attached.first_frame.
//   When the stream breaks with a transient error (UNAVAILABLE, or INTERNAL/UNKNOWN from a reset
//   connection; also the server's stall timeout, below) it re-attaches after a backoff with
//   from_frame = last delivered + 1, so frames are neither lost nor repeated (the server retains
//   recent frames for this). Indices the server
//   sends that do not continue the sequence are dropped (repeats) or counted as gaps; both are
//   reported in StreamCounters so callers and tests can verify.
// - Steering (SetControl, Perturb, Pause, Resume) is thread-safe and never blocks on the network:
//   messages are queued and written in order. A message sent while reconnecting, or not yet
//   acknowledged when the connection broke, is (re)sent on the next attach, and applied once: the
//   stream's attaches carry one random Attach.steering_id, under which the server acknowledges a
//   message it already applied (Ack.duplicate) instead of applying it again. At most
//   client::kMaxUnackedSteering messages wait for their ack (more is RESOURCE_EXHAUSTED: the
//   server stops reading a stream whose acks nobody reads); after the end, FAILED_PRECONDITION.
// - Frames go either to a callback (called on a gRPC thread, one call at a time per stream; keep it
//   short, never Finish() or destroy the stream from it) or, without a callback, to an internal
//   bounded queue read with Next(); a full queue stops reading from the network, so the server's
//   flow control paces an AS_FAST_AS_READ stream to the reader (or, with
//   StreamOptions::drop_oldest_when_full, drops its oldest frame and reads on). A reader that takes
//   nothing for longer than the server's stall timeout (tdbn-server --stall_timeout, 20 s) once the
//   connection's window is full has its call ended by the server (DEADLINE_EXCEEDED); the stream
//   sees that when the reader is back and has taken what the connection held, and re-attaches as
//   after a broken connection, so the reader still gets every frame in order.
#ifndef TDBN_CLIENT_MOTION_CLIENT_H_
#define TDBN_CLIENT_MOTION_CLIENT_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "client/control_spec.h"
#include "tdbn/v1/motion_service.pb.h"

namespace tdbn {

struct ClientOptions {
  std::string target = "localhost:50051";
  std::string tls_ca_file;  // PEM CA bundle; empty = plaintext
  std::string token;        // bearer token; empty = none
  absl::Duration rpc_timeout = absl::Seconds(5);
  // HTTP/2 keepalive: with calls open, the connection is pinged every keepalive_time and counted
  // broken when a ping is not answered within keepalive_timeout, so a stream whose network
  // vanished silently reconnects instead of waiting for frames that never come. 0 = no pings; at
  // least 5 s otherwise (tdbn-server refuses pings more often than that).
  absl::Duration keepalive_time = absl::Seconds(30);
  absl::Duration keepalive_timeout = absl::Seconds(10);
  // Reconnection of streams: consecutive failed attempts before giving up, and the backoff
  // (doubling from initial to max, reset after an attempt the server attached).
  int max_reconnect_attempts = 8;
  absl::Duration reconnect_initial_backoff = absl::Milliseconds(50);
  absl::Duration reconnect_max_backoff = absl::Seconds(2);
};

// What a stream saw: the library's own accounting (not the server's).
struct StreamCounters {
  int64_t frames = 0;      // delivered
  int64_t gaps = 0;        // frames missing between delivered indices (should stay 0)
  int64_t repeats = 0;     // frames received again and dropped (should stay 0)
  int64_t reconnects = 0;  // successful re-attaches
  // Pull mode with StreamOptions::drop_oldest_when_full: frames counted in `frames` that the
  // reader never took, because newer ones pushed them out of the full queue.
  int64_t dropped_oldest = 0;
  int64_t first_frame = -1;  // index of the first delivered frame
  int64_t next_frame = 0;    // index expected next

  // Counts a received frame: false for a repeat (drop it); a jump ahead counts as gaps.
  bool Count(int64_t index) {
    if (first_frame < 0) first_frame = next_frame = index;
    if (index < next_frame) {
      ++repeats;
      return false;
    }
    gaps += index - next_frame;
    next_frame = index + 1;
    ++frames;
    return true;
  }
};

// The steady clock of ReceivedFrame::arrival_ns, nanoseconds.
int64_t SteadyNowNs();
// REALTIME lateness (ms, negative if early) of frame `index` arriving at `arrival_ns` on a schedule
// where frame `first` was due at `origin_ns` and each later one 1/fps after it.
double LatenessMs(int64_t arrival_ns, int64_t origin_ns, int64_t first, int64_t index, double fps);

// The steady-clock time at which frame `attached.first_frame()` is due: from the server's
// first_frame_due_unix_ns (on this machine's wall clock) when it sent one, else `fallback_ns`.
int64_t ScheduleOriginNs(const v1::Attached& attached, int64_t steady_now_ns, int64_t fallback_ns);

// One delivered frame with the client's view of its timing.
struct ReceivedFrame {
  v1::Frame frame;
  int64_t arrival_ns = 0;  // steady clock (absl::GetCurrentTimeNanos is not monotonic)
  // REALTIME: arrival minus the frame's due time on the server's schedule (ScheduleOriginNs +
  // (index - first)/fps of the current attach), milliseconds; negative if early. 0 for
  // AS_FAST_AS_READ.
  double lateness_ms = 0;
};

struct StreamOptions {
  v1::Pacing pacing = v1::PACING_REALTIME;
  std::optional<int64_t> from_frame;  // unset = the session's next frame
  uint32_t max_frames_per_chunk = 0;  // 0 = the server's default
  int64_t max_frames = 0;             // > 0: end the stream (status OK) after this many frames
  size_t queue_capacity = 512;        // pull mode only
  // Pull mode: a full queue drops its oldest frame for each new one instead of pausing reads, so
  // a reader that was away (a renderer's hitch, a game in the background) gets the newest frames,
  // not a backlog of up to the connection's window (seconds to minutes of REALTIME frames), and
  // the server never sees it stall. Off: every frame is delivered, and a full queue paces an
  // AS_FAST_AS_READ stream to its reader.
  bool drop_oldest_when_full = false;
  // Called with every frame, in index order, on a gRPC thread. Unset = pull mode (Next()).
  std::function<void(const ReceivedFrame&)> on_frame;
  // Called once when the stream has ended for good (after the last on_frame), on the client's
  // timer thread; Finish() (and so the destructor) returns after it has. It may Finish() or
  // destroy this stream or another of the client's (whose pending on_done then runs first).
  std::function<void(const absl::Status&)> on_done;
};

class MotionClient;
class MultiStream;          // client/multi_stream.h
struct MultiStreamOptions;  // client/multi_stream.h

class MotionStream {
 public:
  ~MotionStream();  // Finish()es
  MotionStream(const MotionStream&) = delete;
  MotionStream& operator=(const MotionStream&) = delete;

  // INVALID_ARGUMENT for a control without a kind, an unspecified part or a negative `at_frame`;
  // FAILED_PRECONDITION after the stream ended; RESOURCE_EXHAUSTED with too much unacknowledged.
  // With `at_frame` the change is scheduled for that frame (StreamMotionRequest.at_frame); a
  // frame already made when the server reads it ends the stream with OUT_OF_RANGE, so schedule
  // ahead of what an AS_FAST_AS_READ stream has generated (or use MotionClient::UpdateControl,
  // whose status says so).
  absl::Status SetControl(const v1::Control& control,
                          std::optional<int64_t> at_frame = std::nullopt);
  absl::Status SetControl(const client::ControlSpec& control,
                          std::optional<int64_t> at_frame = std::nullopt);
  absl::Status Perturb(v1::BodyPart part, int delay_frames, int duration_frames,
                       std::optional<int64_t> at_frame = std::nullopt);
  absl::Status Pause();
  absl::Status Resume();

  // Pull mode: the next frame, or nullopt on timeout or when the stream has ended (check Done()).
  std::optional<ReceivedFrame> Next(absl::Duration timeout);

  // True once the stream has ended for good and (pull mode) every queued frame was taken.
  bool Done() const;
  // Ends the stream (if still running) and waits until it has and gRPC is done with it (so the
  // stream and its client may be destroyed at once, on any thread that is not gRPC's): OK when it
  // ended by Finish(), max_frames, or the server closing it normally; the error otherwise.
  absl::Status Finish();
  // Waits for the stream to end by itself (max_frames, server, error) up to `timeout`.
  bool WaitDone(absl::Duration timeout);

  StreamCounters counters() const;
  // The session's state as of the latest attach (first_frame, fps, ...).
  v1::Attached attached() const;

  // Tests: breaks the current connection as a network failure would (the call is cancelled and
  // the cancellation treated as transient), to exercise resumption.
  void BreakConnectionForTesting();

  struct State;  // shared with the per-attempt reactors

 private:
  friend class MotionClient;
  explicit MotionStream(std::shared_ptr<State> state) : state_(std::move(state)) {}
  std::shared_ptr<State> state_;
};

class MotionClient {
 public:
  static absl::StatusOr<std::unique_ptr<MotionClient>> Connect(const ClientOptions& options);
  ~MotionClient();

  absl::StatusOr<std::vector<v1::ModelInfo>> ListModels();
  absl::StatusOr<v1::ModelInfo> GetModel(const std::string& name);
  absl::StatusOr<v1::CreateSessionResponse> CreateSession(const v1::CreateSessionRequest& request);
  absl::StatusOr<v1::SessionInfo> GetSession(const std::string& session_id);
  absl::StatusOr<int64_t> CloseSession(const std::string& session_id);  // frames generated
  // Returns applies_from_frame. With `at_frame`, the change is scheduled for that frame
  // (UpdateControlRequest.at_frame).
  absl::StatusOr<int64_t> UpdateControl(const std::string& session_id, const v1::Control& control,
                                        std::optional<int64_t> at_frame = std::nullopt);
  absl::StatusOr<v1::GetStatsResponse> GetStats();
  // grpc.health.v1 Check for `service` ("" = the whole server): true when SERVING.
  absl::StatusOr<bool> CheckHealth(const std::string& service = "");

  // Attaches to `session_id`. Fails only on bad options; attach errors end the stream (on_done /
  // Finish()).
  absl::StatusOr<std::unique_ptr<MotionStream>> Stream(const std::string& session_id,
                                                       StreamOptions options);
  // Attaches to several sessions over one call (attach_many; client/multi_stream.h). Fails only on
  // bad options (no sessions, more than 4096, no on_frame); attach errors end the stream.
  absl::StatusOr<std::unique_ptr<MultiStream>> StreamMany(
      const std::vector<std::string>& session_ids, MultiStreamOptions options);

  const ClientOptions& options() const;

  struct Impl;

 private:
  explicit MotionClient(std::shared_ptr<Impl> impl) : impl_(std::move(impl)) {}
  std::shared_ptr<Impl> impl_;
};

// The wire control for a parsed spec.
v1::Control ToProto(const client::ControlSpec& spec);
// "walk", "gait=0.4", "walk=0.7+run=0.3" (ControlSpec syntax); "" when unset.
std::string ControlToString(const v1::Control& control);
// "left_leg" -> BODY_PART_LEFT_LEG; BODY_PART_UNSPECIFIED if unknown.
v1::BodyPart BodyPartFromName(const std::string& name);

}  // namespace tdbn

#endif  // TDBN_CLIENT_MOTION_CLIENT_H_
