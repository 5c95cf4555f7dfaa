#include "client/motion_client.h"

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "client/frame_copy.h"
#include "client/multi_stream.h"
#include "client/reactor_lifetime.h"
#include "client/read_arena.h"
#include "client/reconnect_backoff.h"
#include "client/steering.h"
#include "client/task_timer.h"
#include "client/transient.h"
#include "core/util/file.h"
#include "core/util/mutex.h"
#include "core/util/tsan_annotations.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "tdbn/v1/motion_service.grpc.pb.h"

namespace tdbn {
namespace {

using StreamRequest = v1::StreamMotionRequest;
using StreamResponse = v1::StreamMotionResponse;

absl::Status ToAbsl(const grpc::Status& status, absl::string_view method) {
  if (status.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                      absl::StrCat(method, ": ", status.error_message()));
}

}  // namespace

struct MotionClient::Impl {
  ClientOptions options;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::MotionService::Stub> stub;
  std::unique_ptr<grpc::health::v1::Health::Stub> health;
  client::TaskTimer timer;

  void Prepare(grpc::ClientContext* context, bool with_deadline) const {
    if (with_deadline) {
      context->set_deadline(std::chrono::system_clock::now() +
                            absl::ToChronoNanoseconds(options.rpc_timeout));
    }
    if (!options.token.empty()) {
      context->AddMetadata("authorization", absl::StrCat("Bearer ", options.token));
    }
  }
};

// ---------------------------------------------------------------------------------------------
// Streaming.

class Attempt;

struct MotionStream::State : std::enable_shared_from_this<MotionStream::State> {
  std::shared_ptr<MotionClient::Impl> client;
  std::string session_id;
  StreamOptions options;

  tdbn::Mutex mu;
  tdbn::CondVar cv;
  Attempt* attempt ABSL_GUARDED_BY(mu) = nullptr;  // null while reconnecting or done
  // The re-attach waiting out its backoff on the client's timer (0: none). It holds no reference
  // to the stream: Finish() cancels it, or waits for it if it is running.
  client::TaskTimer::TaskId reconnect_task ABSL_GUARDED_BY(mu) = 0;
  bool finishing ABSL_GUARDED_BY(mu) = false;  // Finish() or max_frames: cancellation is normal
  bool done ABSL_GUARDED_BY(mu) = false;
  client::TaskTimer::TaskId on_done_task ABSL_GUARDED_BY(mu) = 0;  // Finish() awaits it
  absl::Status final_status ABSL_GUARDED_BY(mu);
  int attempts ABSL_GUARDED_BY(mu) = 0;
  // Attempts not yet deleted. Finish() waits for none to be left, so that a reaction never holds
  // the last reference to the stream: that would destroy the client's channel on a gRPC thread,
  // which frees gRPC 1.51's shared callback completion queue twice when it was the last channel
  // (ASan: a double free in grpc_cq_internal_unref, the program's exit racing it).
  int live_attempts ABSL_GUARDED_BY(mu) = 0;
  client::ReconnectBackoff reconnect ABSL_GUARDED_BY(mu);

  // Outgoing steering messages not yet acknowledged, in send order (sequence > 0).
  std::deque<StreamRequest> unacked ABSL_GUARDED_BY(mu);
  uint64_t next_sequence ABSL_GUARDED_BY(mu) = 1;
  // Attach.steering_id of every attempt: the server applies a resent message only once.
  uint64_t steering_id = 0;

  StreamCounters counters ABSL_GUARDED_BY(mu);
  v1::Attached attached ABSL_GUARDED_BY(mu);
  // The first frame of the first attach that the server accepted: where a re-attach starts while
  // no frame has been delivered yet (the frames made meanwhile are not lost).
  std::optional<int64_t> first_attached_frame ABSL_GUARDED_BY(mu);
  int64_t schedule_origin_ns ABSL_GUARDED_BY(mu) = 0;  // when schedule_first was due
  int64_t schedule_first ABSL_GUARDED_BY(mu) = 0;
  uint64_t resume_sequence ABSL_GUARDED_BY(mu) = 0;     // Resume re-starts the schedule
  std::deque<ReceivedFrame> queue ABSL_GUARDED_BY(mu);  // pull mode

  void StartAttempt(std::shared_ptr<State> self);
  absl::Status Enqueue(StreamRequest request);
  void Finalize(absl::Status status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu);
};

// One StreamMotion call. Lives until OnDone and until no other thread uses it, and starts nothing
// after its read side has ended (client/reactor_lifetime.h). gRPC may run reactions inline from
// Start*/TryCancel, so those are never called with the stream's mutex held.
class Attempt : public grpc::ClientBidiReactor<StreamRequest, StreamResponse> {
 public:
  // `first_writes` = attach followed by resent messages; constructed with the state's mutex held
  // so that no steering message can overtake the attach.
  Attempt(std::shared_ptr<MotionStream::State> state, bool resuming,
          std::deque<StreamRequest> first_writes)
      : state_(std::move(state)),
        resuming_(resuming),
        to_write_(std::move(first_writes)),
        read_arena_(8 << 10),  // one REALTIME frame; a chunk of 64 takes a few more blocks
        read_(read_arena_.Next()) {
    write_ = std::move(to_write_.front());
    to_write_.pop_front();
    writing_ = true;
    ++state_->live_attempts;
  }

  // Deleted on whichever thread used it last, often a gRPC one. The stream's own reference
  // outlives this one (Finish() waits for live_attempts to reach 0), so dropping it here never
  // destroys the stream or its client.
  ~Attempt() override {
    MotionStream::State* state = state_.get();
    state_.reset();
    tdbn::MutexLock lock(&state->mu);
    --state->live_attempts;
    state->cv.SignalAll();
  }

  // Called with the state's mutex NOT held.
  void Start() {
    state_->client->Prepare(&context_, /*with_deadline=*/false);
    state_->client->stub->async()->StreamMotion(&context_, this);
    StreamResponse* read = read_;  // before the hand-off (see Action::read)
    TDBN_HAPPENS_BEFORE(this);
    AddHold();
    StartWrite(&write_);
    StartRead(read);
    StartCall();
  }

  // The following are called with the state's mutex held and return what to do after unlocking.
  struct Action {
    bool write = false;
    // The read to start: taken under the mutex, since OnReadDone renews it under the mutex and
    // gRPC's hand-off orders only what came before TDBN_HAPPENS_BEFORE.
    StreamResponse* read = nullptr;
    bool cancel = false;
    Attempt* attempt = nullptr;
  };
  Action QueueWriteLocked(StreamRequest request) ABSL_EXCLUSIVE_LOCKS_REQUIRED(state_->mu) {
    if (lifetime_.closing()) return {};
    to_write_.push_back(std::move(request));
    return NextWriteLocked();
  }
  Action CancelLocked(bool as_transient) ABSL_EXCLUSIVE_LOCKS_REQUIRED(state_->mu) {
    if (as_transient) break_for_testing_ = true;
    Action action;
    action.cancel = true;
    action.attempt = this;
    lifetime_.Use();
    // A read must be outstanding to see the end of the call.
    if (reads_paused_ && !lifetime_.closing()) {
      reads_paused_ = false;
      action.read = read_;
    }
    return action;
  }
  Action ResumeReadingLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(state_->mu) {
    if (!reads_paused_ || lifetime_.closing()) return {};
    reads_paused_ = false;
    Action action;
    action.read = read_;
    action.attempt = this;
    lifetime_.Use();
    return action;
  }
  // Performs `action` with the mutex released.
  static void Perform(MotionStream::State* state, const Action& action) {
    Attempt* a = action.attempt;
    if (a == nullptr) return;
    TDBN_HAPPENS_BEFORE(a);
    if (action.cancel) a->context_.TryCancel();
    if (action.write) a->StartWrite(&a->write_);
    if (action.read) a->StartRead(action.read);
    a->Release(state);
  }

  // gRPC hands the reactor from the thread that called Start*/TryCancel/RemoveHold to the one
  // that runs the reaction through its own (uninstrumented) queues: each reaction acquires what
  // was released before those calls, and releases on return for OnDone
  // (core/util/tsan_annotations.h).
  void OnWriteDone(bool ok) override {
    TDBN_TSAN_REACTION(this);
    Action action;
    {
      tdbn::MutexLock lock(&state_->mu);
      writing_ = false;
      if (ok) action = NextWriteLocked();
    }
    Perform(state_.get(), action);
  }

  void OnReadDone(bool ok) override {
    TDBN_TSAN_REACTION(this);
    if (!ok) {
      bool remove_hold = false;
      {
        tdbn::MutexLock lock(&state_->mu);
        remove_hold = lifetime_.ReadSideEnded().remove_hold;
      }
      TDBN_HAPPENS_BEFORE(this);
      if (remove_hold) RemoveHold();
      return;
    }
    size_t delivered = 0;
    StreamResponse* read_again = nullptr;
    bool limit_reached = false;
    {
      tdbn::MutexLock lock(&state_->mu);
      HandleResponseLocked(&delivered, &limit_reached);
      // Everything was copied out of the message: the next one is parsed into a fresh arena. Under
      // the mutex, since a paused read is restarted by whichever thread drains the queue.
      read_ = read_arena_.Next();
      // Finishing (max_frames reached), frames are dropped, and a read must be outstanding to
      // see the call end, full queue or not.
      if (state_->options.on_frame || state_->finishing || state_->options.drop_oldest_when_full ||
          state_->queue.size() < state_->options.queue_capacity) {
        read_again = read_;
      } else {
        reads_paused_ = true;
      }
    }
    if (state_->options.on_frame) {
      for (size_t i = 0; i < delivered; ++i) state_->options.on_frame(deliver_[i]);
    }
    TDBN_HAPPENS_BEFORE(this);
    if (limit_reached) context_.TryCancel();
    if (read_again) StartRead(read_again);
  }

  void OnDone(const grpc::Status& status) override {
    TDBN_HAPPENS_AFTER(this);
    MotionStream::State* state = state_.get();
    bool delete_now = false;
    {
      tdbn::MutexLock lock(&state->mu);
      if (state->attempt == this) state->attempt = nullptr;
      delete_now = lifetime_.Done();
      if (state->finishing) {
        state->Finalize(absl::OkStatus());
      } else if (break_for_testing_ || client::IsResumable(status)) {
        if (const std::optional<absl::Duration> delay = state->reconnect.NextDelay()) {
          state->reconnect_task = state->client->timer.After(
              *delay, [state] { state->StartAttempt(state->shared_from_this()); });
        } else {
          state->Finalize(
              absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                           absl::StrCat("StreamMotion: gave up after ", state->reconnect.failures(),
                                        " reconnection attempts: ", status.error_message())));
        }
      } else {
        state->Finalize(ToAbsl(status, "StreamMotion"));
      }
    }
    if (delete_now) delete this;
  }

 private:
  friend struct MotionStream::State;

  Action NextWriteLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(state_->mu) {
    if (writing_ || lifetime_.closing() || to_write_.empty()) return {};
    writing_ = true;
    write_ = std::move(to_write_.front());
    to_write_.pop_front();
    Action action;
    action.write = true;
    action.attempt = this;
    lifetime_.Use();
    return action;
  }

  void Release(MotionStream::State* state) {
    client::ReactorLifetime::Next next;
    {
      tdbn::MutexLock lock(&state->mu);
      next = lifetime_.Unuse();
    }
    TDBN_HAPPENS_BEFORE(this);
    if (next.remove_hold) RemoveHold();
    if (next.delete_now) delete this;
  }

  // Frames for on_frame go to deliver_[0, *delivered), the others to the queue.
  void HandleResponseLocked(size_t* delivered, bool* limit_reached)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(state_->mu) {
    MotionStream::State& s = *state_;
    const int64_t now = SteadyNowNs();
    switch (read_->kind_case()) {
      case StreamResponse::kAttached:
        s.attached = read_->attached();
        if (!s.first_attached_frame.has_value()) {
          s.first_attached_frame = read_->attached().first_frame();
        }
        s.schedule_origin_ns = ScheduleOriginNs(read_->attached(), now, now);
        s.schedule_first = read_->attached().first_frame();
        if (resuming_) ++s.counters.reconnects;
        s.reconnect.Attached();
        break;
      case StreamResponse::kAck: {
        const uint64_t sequence = read_->ack().sequence();
        while (!s.unacked.empty() && s.unacked.front().sequence() <= sequence) {
          s.unacked.pop_front();
        }
        // A duplicate's Resume was applied (and its schedule restarted) before the reconnect.
        if (sequence != 0 && sequence == s.resume_sequence && !read_->ack().duplicate()) {
          s.schedule_origin_ns = now;
          s.schedule_first = read_->ack().applies_from_frame();
        }
        break;
      }
      case StreamResponse::kFrames: {
        const double fps = s.attached.fps() > 0 ? s.attached.fps() : 40.0;
        const bool realtime = s.options.pacing != v1::PACING_AS_FAST_AS_READ;
        for (const v1::Frame& frame : read_->frames().frames()) {
          if (s.finishing) break;
          const int64_t index = frame.index();
          StreamCounters& c = s.counters;
          if (!c.Count(index)) continue;
          ReceivedFrame* received;
          if (s.options.on_frame) {
            if (*delivered == deliver_.size()) deliver_.emplace_back();
            received = &deliver_[(*delivered)++];
          } else {
            if (s.options.drop_oldest_when_full && s.queue.size() >= s.options.queue_capacity) {
              // The oldest frame's storage takes the new one: no allocation per dropped frame.
              ReceivedFrame oldest = std::move(s.queue.front());
              s.queue.pop_front();
              received = &s.queue.emplace_back(std::move(oldest));
              ++c.dropped_oldest;
            } else {
              received = &s.queue.emplace_back();
            }
          }
          received->arrival_ns = now;
          received->lateness_ms =
              realtime ? LatenessMs(now, s.schedule_origin_ns, s.schedule_first, index, fps) : 0;
          OverwriteFrame(frame, &received->frame);
          if (s.options.max_frames > 0 && c.frames >= s.options.max_frames) {
            s.finishing = true;
            *limit_reached = true;
          }
        }
        s.cv.SignalAll();
        break;
      }
      case StreamResponse::kAttachedMany:  // only sent to attach_many streams (MultiStream)
      case StreamResponse::kSessionFrames:
      case StreamResponse::kSessionEnded:
      case StreamResponse::kAckMany:
      case StreamResponse::KIND_NOT_SET:
        break;
    }
  }

  std::shared_ptr<MotionStream::State> state_;
  const bool resuming_;
  grpc::ClientContext context_;
  // Guarded by state_->mu:
  std::deque<StreamRequest> to_write_;
  StreamRequest write_;
  // Reads are parsed on an arena (client/read_arena.h) and on_frame's frames are reused read
  // after read (OverwriteFrame): parsing into a reused heap message and moving its frames out was
  // a third of a load client's CPU at 300k frames/s.
  ReadArena<StreamResponse> read_arena_;  // touched only by the reading side, like read_
  StreamResponse* read_;  // one read outstanding; renewed only under the state's mutex
  std::vector<ReceivedFrame> deliver_;  // touched only by OnReadDone
  bool writing_ = false;
  bool reads_paused_ = false;
  bool break_for_testing_ = false;
  client::ReactorLifetime lifetime_;
};

void MotionStream::State::StartAttempt(std::shared_ptr<State> self) {
  std::deque<StreamRequest> first_writes;
  Attempt* attempt = nullptr;
  {
    tdbn::MutexLock lock(&mu);
    reconnect_task = 0;
    if (done) return;
    if (finishing) {
      Finalize(absl::OkStatus());
      return;
    }
    StreamRequest attach;
    v1::Attach* a = attach.mutable_attach();
    a->set_session_id(session_id);
    a->set_pacing(options.pacing);
    a->set_max_frames_per_chunk(options.max_frames_per_chunk);
    a->set_steering_id(steering_id);
    const bool resuming = counters.first_frame >= 0 || attempts > 0;
    if (counters.first_frame >= 0) {
      a->set_from_frame(counters.next_frame);
    } else if (first_attached_frame.has_value()) {
      a->set_from_frame(*first_attached_frame);
    } else if (options.from_frame.has_value()) {
      a->set_from_frame(*options.from_frame);
    }
    first_writes.push_back(std::move(attach));
    for (const StreamRequest& pending : unacked) first_writes.push_back(pending);
    ++attempts;
    attempt = new Attempt(self, resuming, std::move(first_writes));
    this->attempt = attempt;
  }
  attempt->Start();
}

absl::Status MotionStream::State::Enqueue(StreamRequest request) {
  Attempt::Action action;
  {
    tdbn::MutexLock lock(&mu);
    if (done) return absl::FailedPreconditionError("the stream has ended");
    if (unacked.size() >= client::kMaxUnackedSteering) {
      return client::TooMuchUnackedSteering(unacked.size());
    }
    request.set_sequence(next_sequence++);
    if (request.has_resume()) resume_sequence = request.sequence();
    unacked.push_back(request);
    if (attempt != nullptr) action = attempt->QueueWriteLocked(std::move(request));
  }
  Attempt::Perform(this, action);
  return absl::OkStatus();
}

void MotionStream::State::Finalize(absl::Status status) {
  if (done) return;
  done = true;
  final_status = std::move(status);
  cv.SignalAll();
  if (options.on_done) {
    // Called outside our lock, on the timer's thread. The task holds its own copy of the callback
    // and nothing of the stream: on_done may destroy the stream, and the stream (Finish()) waits
    // for the task, so neither outlives the other's use of it.
    on_done_task = client->timer.After(
        absl::ZeroDuration(),
        [on_done = options.on_done, status = final_status] { on_done(status); });
  }
}

MotionStream::~MotionStream() { Finish().IgnoreError(); }

absl::Status MotionStream::SetControl(const v1::Control& control, std::optional<int64_t> at_frame) {
  absl::StatusOr<StreamRequest> request = client::SetControlRequest(control, at_frame);
  if (!request.ok()) return request.status();
  return state_->Enqueue(*std::move(request));
}

absl::Status MotionStream::SetControl(const client::ControlSpec& control,
                                      std::optional<int64_t> at_frame) {
  return SetControl(ToProto(control), at_frame);
}

absl::Status MotionStream::Perturb(v1::BodyPart part, int delay_frames, int duration_frames,
                                   std::optional<int64_t> at_frame) {
  absl::StatusOr<StreamRequest> request =
      client::PerturbRequest(part, delay_frames, duration_frames, at_frame);
  if (!request.ok()) return request.status();
  return state_->Enqueue(*std::move(request));
}

absl::Status MotionStream::Pause() {
  StreamRequest request;
  request.mutable_pause();
  return state_->Enqueue(std::move(request));
}

absl::Status MotionStream::Resume() {
  StreamRequest request;
  request.mutable_resume();
  return state_->Enqueue(std::move(request));
}

std::optional<ReceivedFrame> MotionStream::Next(absl::Duration timeout) {
  State& s = *state_;
  std::optional<ReceivedFrame> out;
  Attempt::Action action;
  {
    tdbn::MutexLock lock(&s.mu);
    const absl::Time deadline = absl::Now() + timeout;
    while (s.queue.empty() && !s.done) {
      if (s.cv.WaitWithDeadline(&s.mu, deadline)) break;
    }
    if (s.queue.empty()) return std::nullopt;
    out = std::move(s.queue.front());
    s.queue.pop_front();
    if (s.attempt != nullptr && s.queue.size() <= s.options.queue_capacity / 2) {
      action = s.attempt->ResumeReadingLocked();
    }
  }
  Attempt::Perform(&s, action);
  return out;
}

bool MotionStream::Done() const {
  tdbn::MutexLock lock(&state_->mu);
  return state_->done && state_->queue.empty();
}

absl::Status MotionStream::Finish() {
  State& s = *state_;
  Attempt::Action action;
  client::TaskTimer::TaskId reconnect_task = 0;
  {
    tdbn::MutexLock lock(&s.mu);
    if (!s.done) {
      s.finishing = true;
      if (s.attempt != nullptr) {
        action = s.attempt->CancelLocked(/*as_transient=*/false);
      } else if (s.reconnect_task != 0) {
        s.Finalize(absl::OkStatus());
      }
    }
    reconnect_task = s.reconnect_task;  // finishing: none is scheduled after this one
  }
  Attempt::Perform(&s, action);
  // A re-attach still waiting is dropped; one already running finds the stream finishing.
  s.client->timer.Cancel(reconnect_task);
  client::TaskTimer::TaskId on_done_task = 0;
  absl::Status status;
  {
    tdbn::MutexLock lock(&s.mu);
    // The last attempt's deletion too (see State::live_attempts).
    while (!s.done || s.live_attempts > 0) s.cv.Wait(&s.mu);
    on_done_task = s.on_done_task;
    status = s.final_status;
  }
  // On the timer's thread (on_done finishing or destroying a stream) this does not wait for
  // itself.
  s.client->timer.Await(on_done_task);
  return status;
}

bool MotionStream::WaitDone(absl::Duration timeout) {
  State& s = *state_;
  tdbn::MutexLock lock(&s.mu);
  const absl::Time deadline = absl::Now() + timeout;
  while (!s.done) {
    if (s.cv.WaitWithDeadline(&s.mu, deadline)) break;
  }
  return s.done;
}

StreamCounters MotionStream::counters() const {
  tdbn::MutexLock lock(&state_->mu);
  return state_->counters;
}

v1::Attached MotionStream::attached() const {
  tdbn::MutexLock lock(&state_->mu);
  return state_->attached;
}

void MotionStream::BreakConnectionForTesting() {
  State& s = *state_;
  Attempt::Action action;
  {
    tdbn::MutexLock lock(&s.mu);
    if (s.attempt != nullptr && !s.done) action = s.attempt->CancelLocked(/*as_transient=*/true);
  }
  Attempt::Perform(&s, action);
}

// ---------------------------------------------------------------------------------------------
// MotionClient.

absl::StatusOr<std::unique_ptr<MotionClient>> MotionClient::Connect(const ClientOptions& options) {
  if (options.target.empty()) return absl::InvalidArgumentError("Connect: empty server address");
  if (options.rpc_timeout <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError("Connect: rpc_timeout must be positive");
  }
  if (options.keepalive_time != absl::ZeroDuration() &&
      (options.keepalive_time < absl::Seconds(5) || options.keepalive_time > absl::Hours(24))) {
    return absl::InvalidArgumentError("Connect: keepalive_time must be 0 or in [5s, 24h]");
  }
  if (options.keepalive_timeout < absl::Seconds(1) || options.keepalive_timeout > absl::Hours(1)) {
    return absl::InvalidArgumentError("Connect: keepalive_timeout must be in [1s, 1h]");
  }
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (options.tls_ca_file.empty()) {
    credentials = grpc::InsecureChannelCredentials();
  } else {
    absl::StatusOr<std::string> ca = util::ReadFile(options.tls_ca_file, int64_t{1} << 20);
    if (!ca.ok()) {
      return absl::Status(ca.status().code(),
                          absl::StrCat("Connect: TLS CA file: ", ca.status().message()));
    }
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = *ca;
    credentials = grpc::SslCredentials(ssl);
  }
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 2000);
  if (options.keepalive_time > absl::ZeroDuration()) {
    args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS,
                static_cast<int>(absl::ToInt64Milliseconds(options.keepalive_time)));
    args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS,
                static_cast<int>(absl::ToInt64Milliseconds(options.keepalive_timeout)));
    // A stream's client sends no data while it only reads: no limit on pings without data
    // applies (as on the server).
    args.SetInt(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
    args.SetInt(GRPC_ARG_HTTP2_MIN_SENT_PING_INTERVAL_WITHOUT_DATA_MS,
                static_cast<int>(absl::ToInt64Milliseconds(options.keepalive_time)));
  }
  // Each MotionClient gets its own connection (tdbn-load spreads streams over several).
  static std::atomic<int> instances{0};
  args.SetInt("tdbn.client_instance", instances.fetch_add(1));
  auto impl = std::make_shared<Impl>();
  impl->options = options;
  impl->channel = grpc::CreateCustomChannel(options.target, credentials, args);
  impl->stub = v1::MotionService::NewStub(impl->channel);
  impl->health = grpc::health::v1::Health::NewStub(impl->channel);
  return std::unique_ptr<MotionClient>(new MotionClient(std::move(impl)));
}

MotionClient::~MotionClient() = default;

const ClientOptions& MotionClient::options() const { return impl_->options; }

absl::StatusOr<std::vector<v1::ModelInfo>> MotionClient::ListModels() {
  grpc::ClientContext context;
  impl_->Prepare(&context, true);
  v1::ListModelsResponse response;
  absl::Status status = ToAbsl(impl_->stub->ListModels(&context, {}, &response), "ListModels");
  if (!status.ok()) return status;
  return std::vector<v1::ModelInfo>(response.models().begin(), response.models().end());
}

absl::StatusOr<v1::ModelInfo> MotionClient::GetModel(const std::string& name) {
  grpc::ClientContext context;
  impl_->Prepare(&context, true);
  v1::GetModelRequest request;
  request.set_model(name);
  v1::GetModelResponse response;
  absl::Status status = ToAbsl(impl_->stub->GetModel(&context, request, &response), "GetModel");
  if (!status.ok()) return status;
  return std::move(*response.mutable_model());
}

absl::StatusOr<v1::CreateSessionResponse> MotionClient::CreateSession(
    const v1::CreateSessionRequest& request) {
  grpc::ClientContext context;
  impl_->Prepare(&context, true);
  v1::CreateSessionResponse response;
  absl::Status status =
      ToAbsl(impl_->stub->CreateSession(&context, request, &response), "CreateSession");
  if (!status.ok()) return status;
  return response;
}

absl::StatusOr<v1::SessionInfo> MotionClient::GetSession(const std::string& session_id) {
  grpc::ClientContext context;
  impl_->Prepare(&context, true);
  v1::GetSessionRequest request;
  request.set_session_id(session_id);
  v1::GetSessionResponse response;
  absl::Status status = ToAbsl(impl_->stub->GetSession(&context, request, &response), "GetSession");
  if (!status.ok()) return status;
  return std::move(*response.mutable_session());
}

absl::StatusOr<int64_t> MotionClient::CloseSession(const std::string& session_id) {
  grpc::ClientContext context;
  impl_->Prepare(&context, true);
  v1::CloseSessionRequest request;
  request.set_session_id(session_id);
  v1::CloseSessionResponse response;
  absl::Status status =
      ToAbsl(impl_->stub->CloseSession(&context, request, &response), "CloseSession");
  if (!status.ok()) return status;
  return response.frames_generated();
}

absl::StatusOr<int64_t> MotionClient::UpdateControl(const std::string& session_id,
                                                    const v1::Control& control,
                                                    std::optional<int64_t> at_frame) {
  grpc::ClientContext context;
  impl_->Prepare(&context, true);
  v1::UpdateControlRequest request;
  request.set_session_id(session_id);
  *request.mutable_control() = control;
  if (at_frame.has_value()) request.set_at_frame(*at_frame);
  v1::UpdateControlResponse response;
  absl::Status status =
      ToAbsl(impl_->stub->UpdateControl(&context, request, &response), "UpdateControl");
  if (!status.ok()) return status;
  return response.applies_from_frame();
}

absl::StatusOr<v1::GetStatsResponse> MotionClient::GetStats() {
  grpc::ClientContext context;
  impl_->Prepare(&context, true);
  v1::GetStatsResponse response;
  absl::Status status = ToAbsl(impl_->stub->GetStats(&context, {}, &response), "GetStats");
  if (!status.ok()) return status;
  return response;
}

absl::StatusOr<bool> MotionClient::CheckHealth(const std::string& service) {
  grpc::ClientContext context;
  impl_->Prepare(&context, true);
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  absl::Status status = ToAbsl(impl_->health->Check(&context, request, &response), "Health.Check");
  if (!status.ok()) return status;
  return response.status() == grpc::health::v1::HealthCheckResponse::SERVING;
}

absl::StatusOr<std::unique_ptr<MotionStream>> MotionClient::Stream(const std::string& session_id,
                                                                   StreamOptions options) {
  if (session_id.empty()) return absl::InvalidArgumentError("Stream: empty session id");
  if (options.max_frames < 0) return absl::InvalidArgumentError("Stream: max_frames < 0");
  if (!options.on_frame && options.queue_capacity < 2) {
    return absl::InvalidArgumentError("Stream: queue_capacity must be >= 2");
  }
  auto state = std::make_shared<MotionStream::State>();
  state->client = impl_;
  state->session_id = session_id;
  state->options = std::move(options);
  state->steering_id = client::NewSteeringId();
  {
    tdbn::MutexLock lock(&state->mu);
    state->reconnect = client::ReconnectBackoff(impl_->options.max_reconnect_attempts,
                                                impl_->options.reconnect_initial_backoff,
                                                impl_->options.reconnect_max_backoff);
  }
  state->StartAttempt(state);
  return std::unique_ptr<MotionStream>(new MotionStream(std::move(state)));
}

absl::StatusOr<std::unique_ptr<MultiStream>> MotionClient::StreamMany(
    const std::vector<std::string>& session_ids, MultiStreamOptions options) {
  if (session_ids.empty() || session_ids.size() > 4096) {
    return absl::InvalidArgumentError(
        absl::StrCat("StreamMany: needs 1 to 4096 sessions, got ", session_ids.size()));
  }
  if (!options.on_frame) return absl::InvalidArgumentError("StreamMany: on_frame is required");
  if (options.max_frames_per_session < 0) {
    return absl::InvalidArgumentError("StreamMany: max_frames_per_session < 0");
  }
  for (size_t size :
       {options.from_frames.size(), options.steering_ids.size(), options.first_sequences.size()}) {
    if (size != 0 && size != session_ids.size()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "StreamMany: from_frames, steering_ids and first_sequences need one entry per session (",
          session_ids.size(), ") or none, got ", size));
    }
  }
  internal::MultiStreamHost host;
  host.keep_alive = impl_;
  Impl* const impl = impl_.get();  // kept alive by keep_alive as long as the host
  host.stub = impl->stub.get();
  host.prepare = [impl](grpc::ClientContext* context) { impl->Prepare(context, false); };
  host.timer = &impl->timer;
  host.max_reconnect_attempts = impl->options.max_reconnect_attempts;
  host.initial_backoff = impl->options.reconnect_initial_backoff;
  host.max_backoff = impl->options.reconnect_max_backoff;
  return internal::StartMultiStream(std::move(host), session_ids, std::move(options));
}

int64_t SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

double LatenessMs(int64_t arrival_ns, int64_t origin_ns, int64_t first, int64_t index, double fps) {
  const double due_ns = origin_ns + (index - first) / fps * 1e9;
  return (arrival_ns - due_ns) / 1e6;
}

int64_t ScheduleOriginNs(const v1::Attached& attached, int64_t steady_now_ns, int64_t fallback_ns) {
  if (attached.first_frame_due_unix_ns() == 0) return fallback_ns;
  return steady_now_ns - (absl::GetCurrentTimeNanos() - attached.first_frame_due_unix_ns());
}

// ---------------------------------------------------------------------------------------------
// Conversions.

v1::Control ToProto(const client::ControlSpec& spec) {
  v1::Control control;
  switch (spec.kind) {
    case client::ControlSpec::Kind::kNamed:
      control.set_named(spec.name);
      break;
    case client::ControlSpec::Kind::kGait:
      control.set_gait(spec.gait);
      break;
    case client::ControlSpec::Kind::kMix:
      for (const auto& [name, weight] : spec.mix) {
        v1::ControlWeight* w = control.mutable_mix()->add_weights();
        w->set_name(name);
        w->set_weight(weight);
      }
      break;
  }
  return control;
}

std::string ControlToString(const v1::Control& control) {
  switch (control.kind_case()) {
    case v1::Control::kNamed:
      return control.named();
    case v1::Control::kGait:
      return client::ControlSpec::Gait(control.gait()).ToString();
    case v1::Control::kMix: {
      std::vector<std::pair<std::string, float>> weights;
      for (const v1::ControlWeight& w : control.mix().weights()) {
        weights.emplace_back(w.name(), w.weight());
      }
      return client::ControlSpec::Mix(std::move(weights)).ToString();
    }
    case v1::Control::KIND_NOT_SET:
      break;
  }
  return "";
}

v1::BodyPart BodyPartFromName(const std::string& name) {
  if (name == "trunk") return v1::BODY_PART_TRUNK;
  if (name == "left_arm") return v1::BODY_PART_LEFT_ARM;
  if (name == "right_arm") return v1::BODY_PART_RIGHT_ARM;
  if (name == "left_leg") return v1::BODY_PART_LEFT_LEG;
  if (name == "right_leg") return v1::BODY_PART_RIGHT_LEG;
  return v1::BODY_PART_UNSPECIFIED;
}

}  // namespace tdbn
