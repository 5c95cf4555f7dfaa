#include "client/multi_stream.h"

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <chrono>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "client/frame_copy.h"
#include "client/reactor_lifetime.h"
#include "client/read_arena.h"
#include "client/reconnect_backoff.h"
#include "client/steering.h"
#include "client/transient.h"
#include "core/util/mutex.h"
#include "core/util/tsan_annotations.h"

namespace tdbn {
namespace {

using StreamRequest = v1::StreamMotionRequest;
using StreamResponse = v1::StreamMotionResponse;

// The server's limit on requests per steer_many (server/stream_request.h).
constexpr size_t kMaxSteeringPerMessage = 16384;

// `options` with a steering id for each of `n` slots: those given, random for the rest.
MultiStreamOptions WithSteeringIds(MultiStreamOptions options, int n) {
  options.steering_ids.resize(n, 0);
  for (uint64_t& id : options.steering_ids) {
    if (id == 0) id = client::NewSteeringId();
  }
  return options;
}

// One first steering sequence per slot: those given (0 = 1), 1 for the rest.
std::vector<uint64_t> FirstSequences(std::vector<uint64_t> given, int n) {
  given.resize(n, 1);
  for (uint64_t& first : given) first = std::max<uint64_t>(first, 1);
  return given;
}

}  // namespace

struct MultiStream::State : std::enable_shared_from_this<MultiStream::State> {
  State(internal::MultiStreamHost h, std::vector<std::string> ids, MultiStreamOptions o)
      : host(std::move(h)),
        session_ids(std::move(ids)),
        n(static_cast<int>(session_ids.size())),
        options(WithSteeringIds(std::move(o), n)),
        reconnect(host.max_reconnect_attempts, host.initial_backoff, host.max_backoff),
        counters(n),
        first_attached_frame(n),
        origin_ns(n, 0),
        schedule_first(n, 0),
        ended(n, false),
        next_sequence(FirstSequences(options.first_sequences, n)),
        resume_sequence(n, 0),
        unacked(n) {}

  const internal::MultiStreamHost host;
  const std::vector<std::string> session_ids;
  const int n;
  const MultiStreamOptions options;  // every slot with a steering id

  mutable tdbn::Mutex mu;
  tdbn::CondVar cv;
  Call* call ABSL_GUARDED_BY(mu) = nullptr;    // null while reconnecting or done
  bool finishing ABSL_GUARDED_BY(mu) = false;  // Finish() or max_frames_per_session
  bool done ABSL_GUARDED_BY(mu) = false;
  absl::Status final_status ABSL_GUARDED_BY(mu);
  int attempts ABSL_GUARDED_BY(mu) = 0;
  // Calls not yet deleted. Finish() waits for none to be left, so that a reaction never holds the
  // last reference to the stream and its host (see MotionStream::State::live_attempts).
  int live_calls ABSL_GUARDED_BY(mu) = 0;
  // The re-attach waiting on the host's timer (0: none). It holds no reference to the stream:
  // Finish() cancels it, or waits for it if it is running.
  client::TaskTimer::TaskId reconnect_task ABSL_GUARDED_BY(mu) = 0;
  client::ReconnectBackoff reconnect ABSL_GUARDED_BY(mu);

  // Per slot:
  std::vector<StreamCounters> counters ABSL_GUARDED_BY(mu);
  v1::AttachedMany attached ABSL_GUARDED_BY(mu);  // one per slot once the first reply is in
  // The first frame of the first attach the server accepted: where a re-attach starts while no
  // frame has been delivered yet (the frames made meanwhile are not lost).
  std::vector<std::optional<int64_t>> first_attached_frame ABSL_GUARDED_BY(mu);
  std::vector<int64_t> origin_ns ABSL_GUARDED_BY(mu);       // when schedule_first was due
  std::vector<int64_t> schedule_first ABSL_GUARDED_BY(mu);  // (REALTIME lateness)
  std::vector<bool> ended ABSL_GUARDED_BY(mu);              // its session ended on the server
  int completed ABSL_GUARDED_BY(mu) = 0;
  int settled ABSL_GUARDED_BY(mu) = 0;  // slots complete or ended
  std::vector<uint64_t> next_sequence ABSL_GUARDED_BY(mu);
  std::vector<uint64_t> resume_sequence ABSL_GUARDED_BY(mu);  // a Resume restarts the schedule
  // Steering sent and not yet acknowledged, in send order (slot unset: each call sets its own).
  std::vector<std::deque<StreamRequest>> unacked ABSL_GUARDED_BY(mu);
  size_t unacked_total ABSL_GUARDED_BY(mu) = 0;  // over every slot

  // Slot `slot`'s session has ended on the server: false if it was known to already. Its
  // steering will never be acknowledged, and the slot is settled.
  bool MarkEndedLocked(uint32_t slot) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    if (ended[slot]) return false;
    ended[slot] = true;
    unacked_total -= unacked[slot].size();
    unacked[slot].clear();
    if (!CompleteLocked(slot)) ++settled;
    return true;
  }

  void StartCall(const std::shared_ptr<State>& self);
  // Schedules StartCall after `delay` on the client's timer. The task holds no reference (the
  // stream may be dropped meanwhile); Finish() cancels it.
  void ReattachAfterLocked(absl::Duration delay) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    State* state = this;
    reconnect_task =
        host.timer->After(delay, [state] { state->StartCall(state->shared_from_this()); });
  }
  // After a re-attach failed NOT_FOUND: reports the sessions that are gone (a GetSession for each,
  // all in flight at once, waited for here) as ended and attaches the others again; ends the
  // stream with `why` if none is.
  void DropGoneAndStartCall(const std::shared_ptr<State>& self, const absl::Status& why);
  absl::Status Send(uint32_t slot, StreamRequest request);
  absl::Status Finish();
  bool WaitDone(absl::Duration timeout);
  MultiStreamOptions ResumeOptions() const;

  // Slot `s` has delivered max_frames_per_session frames.
  bool CompleteLocked(uint32_t s) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    return options.max_frames_per_session > 0 &&
           counters[s].frames >= options.max_frames_per_session;
  }
  // Where slot `s` goes on: after its last delivered frame, else from the first frame attached.
  std::optional<int64_t> ResumeFromLocked(int s) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    if (counters[s].first_frame >= 0) return counters[s].next_frame;
    if (first_attached_frame[s].has_value()) return first_attached_frame[s];
    if (static_cast<size_t>(s) < options.from_frames.size()) return options.from_frames[s];
    return std::nullopt;
  }
  void Finalize(absl::Status status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    if (done) return;
    done = true;
    call = nullptr;
    final_status = std::move(status);
    cv.SignalAll();
  }
};

// One StreamMotion call of the stream, attaching the sessions of `slots` (call slot i is the
// stream's slot slots[i]). Lives until OnDone and until no other thread uses it, and starts
// nothing after its read side has ended (client/reactor_lifetime.h). gRPC may run reactions inline
// from Start*/TryCancel, so those are never called with the state's mutex held.
class MultiStream::Call final : public grpc::ClientBidiReactor<StreamRequest, StreamResponse> {
 public:
  // `first_writes` = the attach, then the steering to send again (in this call's slots);
  // constructed with the state's mutex held so that no steering overtakes them.
  Call(std::shared_ptr<State> state, std::vector<uint32_t> slots, bool resuming,
       std::deque<StreamRequest> first_writes)
      : state_(std::move(state)),
        slots_(std::move(slots)),
        call_slot_(state_->n, -1),
        resuming_(resuming),
        sent_ns_(SteadyNowNs()),
        to_write_(std::move(first_writes)),
        read_arena_(256 << 10),  // a 100-frame message fits the first block
        read_(read_arena_.Next()) {
    for (size_t i = 0; i < slots_.size(); ++i) call_slot_[slots_[i]] = static_cast<int>(i);
    write_ = std::move(to_write_.front());
    to_write_.pop_front();
    writing_ = true;
    ++state_->live_calls;
  }

  // Deleted on whichever thread used it last, often a gRPC one. The stream's own reference
  // outlives this one (Finish() waits for live_calls to reach 0), so dropping it here never
  // destroys the stream or its host.
  ~Call() override {
    State* state = state_.get();
    state_.reset();
    tdbn::MutexLock lock(&state->mu);
    --state->live_calls;
    state->cv.SignalAll();
  }

  // Called with the state's mutex NOT held.
  void Start() {
    state_->host.prepare(&context_);
    state_->host.stub->async()->StreamMotion(&context_, this);
    StreamResponse* const read = read_;  // before the hand-off (OnReadDone renews it)
    TDBN_HAPPENS_BEFORE(this);
    AddHold();
    StartWrite(&write_);
    StartRead(read);
    StartCall();
  }

  // This call's slot for the stream's `slot`, or -1 if this call did not attach it.
  int CallSlot(uint32_t slot) const { return call_slot_[slot]; }

  // Called with the state's mutex held; they return what to do once it is released (Perform).
  struct Action {
    bool write = false;
    bool cancel = false;
    Call* call = nullptr;
  };
  Action QueueWriteLocked(StreamRequest request) ABSL_EXCLUSIVE_LOCKS_REQUIRED(state_->mu) {
    if (lifetime_.closing() || write_failed_) return {};
    to_write_.push_back(std::move(request));
    return NextWriteLocked();
  }
  Action CancelLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(state_->mu) {
    Action action;
    action.cancel = true;
    action.call = this;
    lifetime_.Use();
    return action;
  }
  static void Perform(const Action& action) {
    Call* const call = action.call;
    if (call == nullptr) return;
    TDBN_HAPPENS_BEFORE(call);
    if (action.cancel) call->context_.TryCancel();
    if (action.write) call->StartWrite(&call->write_);
    call->Release();
  }

  // gRPC hands the reactor from the thread that called Start*/TryCancel/RemoveHold to the one that
  // runs the reaction through its own (uninstrumented) queues: each reaction acquires what was
  // released before those calls, and releases on return for OnDone
  // (core/util/tsan_annotations.h).
  void OnWriteDone(bool ok) override {
    TDBN_TSAN_REACTION(this);
    Action action;
    {
      tdbn::MutexLock lock(&state_->mu);
      writing_ = false;
      if (ok) {
        action = NextWriteLocked();
      } else {
        write_failed_ = true;  // the call is ending; OnDone follows
        to_write_.clear();
      }
    }
    Perform(action);
  }

  void OnReadDone(bool ok) override {
    TDBN_TSAN_REACTION(this);
    if (!ok) {  // the call is over: OnDone follows once nothing holds it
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
    ended_now_.clear();
    bool finish = false;
    StreamResponse* read_again = nullptr;
    {
      tdbn::MutexLock lock(&state_->mu);
      HandleResponseLocked(&delivered, &finish);
      read_again = read_ = read_arena_.Next();  // everything was copied out of the last one
    }
    const MultiStreamOptions& options = state_->options;
    for (size_t i = 0; i < delivered; ++i) options.on_frame(deliver_[i].slot, deliver_[i].frame);
    if (options.on_session_ended) {
      for (const auto& [slot, status] : ended_now_) options.on_session_ended(slot, status);
    }
    TDBN_HAPPENS_BEFORE(this);
    if (finish) context_.TryCancel();  // every session has its frames: the stream ends OK
    StartRead(read_again);             // (a read must be outstanding to see the call end)
  }

  void OnDone(const grpc::Status& status) override {
    TDBN_HAPPENS_AFTER(this);
    State* state = state_.get();
    bool delete_now = false;
    {
      tdbn::MutexLock lock(&state->mu);
      if (state->call == this) state->call = nullptr;
      delete_now = lifetime_.Done();
      // A broken connection (or a reader back from a stall), and a session left to attach again.
      const bool resumable =
          client::IsResumable(status) &&
          std::find(state->ended.begin(), state->ended.end(), false) != state->ended.end();
      const auto code = static_cast<absl::StatusCode>(status.error_code());
      if (state->done) {
        // Already ended: nothing to schedule.
      } else if (state->finishing) {
        state->Finalize(absl::OkStatus());
      } else if (resuming_ && !attached_ && code == absl::StatusCode::kNotFound) {
        // A session ended while the connection was down (its session_ended went with it), and
        // attach_many is all or nothing: find which, and go on with the others.
        const absl::Status why(code, status.error_message());
        state->reconnect_task = state->host.timer->After(absl::ZeroDuration(), [state, why] {
          state->DropGoneAndStartCall(state->shared_from_this(), why);
        });
      } else if (const std::optional<absl::Duration> delay =
                     resumable ? state->reconnect.NextDelay() : std::nullopt) {
        state->ReattachAfterLocked(*delay);
      } else if (resumable && state->reconnect.max_attempts() > 0) {
        state->Finalize(absl::Status(
            code,
            absl::StrCat("StreamMotion(attach_many): gave up after ", state->reconnect.failures(),
                         " reconnection attempts: ", status.error_message())));
      } else {
        state->Finalize(absl::Status(
            code, absl::StrCat("StreamMotion(attach_many): ", status.error_message())));
      }
    }
    if (delete_now) delete this;
  }

 private:
  Action NextWriteLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(state_->mu) {
    if (writing_ || lifetime_.closing() || write_failed_ || to_write_.empty()) return {};
    if (to_write_.size() == 1) {
      write_ = std::move(to_write_.front());
      to_write_.pop_front();
    } else {
      // What queued while the last write was in flight goes as one steer_many: steering all of a
      // stream's sessions at once costs both sides one message, not one per session.
      write_.Clear();
      auto* requests = write_.mutable_steer_many()->mutable_requests();
      const size_t n = std::min<size_t>(to_write_.size(), kMaxSteeringPerMessage);
      requests->Reserve(static_cast<int>(n));
      for (size_t i = 0; i < n; ++i) {
        *requests->Add() = std::move(to_write_.front());
        to_write_.pop_front();
      }
    }
    writing_ = true;
    Action action;
    action.write = true;
    action.call = this;
    lifetime_.Use();
    return action;
  }

  void Release() {
    client::ReactorLifetime::Next next;
    {
      tdbn::MutexLock lock(&state_->mu);
      next = lifetime_.Unuse();
    }
    TDBN_HAPPENS_BEFORE(this);
    if (next.remove_hold) RemoveHold();
    if (next.delete_now) delete this;
  }

  void AcknowledgedLocked(const v1::Ack& ack, int64_t now)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(state_->mu) {
    State& s = *state_;
    if (ack.slot() >= slots_.size()) return;
    const uint32_t slot = slots_[ack.slot()];
    std::deque<StreamRequest>& pending = s.unacked[slot];
    while (!pending.empty() && pending.front().sequence() <= ack.sequence()) {
      pending.pop_front();
      --s.unacked_total;
    }
    // A duplicate's Resume was applied (and its schedule restarted) before the re-attach.
    if (ack.sequence() == s.resume_sequence[slot] && !ack.duplicate()) {
      s.origin_ns[slot] = now;
      s.schedule_first[slot] = ack.applies_from_frame();
    }
  }

  // Frames for on_frame go to deliver_[0, *delivered), ended sessions to ended_now_.
  void HandleResponseLocked(size_t* delivered, bool* finish)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(state_->mu) {
    State& s = *state_;
    const int64_t now = SteadyNowNs();
    switch (read_->kind_case()) {
      case StreamResponse::kAttachedMany: {
        const v1::AttachedMany& reply = read_->attached_many();
        while (s.attached.sessions_size() < s.n) s.attached.add_sessions();
        for (int i = 0; i < reply.sessions_size() && i < static_cast<int>(slots_.size()); ++i) {
          const uint32_t slot = slots_[i];
          const v1::Attached& attached = reply.sessions(i);
          *s.attached.mutable_sessions(static_cast<int>(slot)) = attached;
          if (!s.first_attached_frame[slot].has_value()) {
            s.first_attached_frame[slot] = attached.first_frame();
          }
          s.origin_ns[slot] = ScheduleOriginNs(attached, now, sent_ns_);
          s.schedule_first[slot] = attached.first_frame();
          if (resuming_) ++s.counters[slot].reconnects;
        }
        attached_ = true;
        s.reconnect.Attached();
        break;
      }
      case StreamResponse::kAck:
        AcknowledgedLocked(read_->ack(), now);
        break;
      case StreamResponse::kAckMany:
        for (const v1::Ack& ack : read_->ack_many().acks()) AcknowledgedLocked(ack, now);
        break;
      case StreamResponse::kSessionFrames: {
        const int64_t max_frames = s.options.max_frames_per_session;
        for (const v1::SlotChunk& chunk : read_->session_frames().chunks()) {
          if (s.finishing) break;
          if (chunk.slot() >= slots_.size()) continue;
          const uint32_t slot = slots_[chunk.slot()];
          const bool known = static_cast<int>(slot) < s.attached.sessions_size();
          const double fps = known && s.attached.sessions(static_cast<int>(slot)).fps() > 0
                                 ? s.attached.sessions(static_cast<int>(slot)).fps()
                                 : 40.0;
          StreamCounters& c = s.counters[slot];
          for (const v1::Frame& frame : chunk.chunk().frames()) {
            // A session that has its max_frames_per_session waits for the others silently.
            if (max_frames > 0 && c.frames >= max_frames) break;
            const int64_t index = frame.index();
            if (!c.Count(index)) continue;
            if (c.frames == max_frames) {
              ++s.completed;
              if (!s.ended[slot]) ++s.settled;
            }
            if (*delivered == deliver_.size()) deliver_.emplace_back();
            Delivery& d = deliver_[(*delivered)++];
            d.slot = slot;
            d.frame.arrival_ns = now;
            d.frame.lateness_ms =
                s.options.pacing != v1::PACING_AS_FAST_AS_READ
                    ? LatenessMs(now, s.origin_ns[slot], s.schedule_first[slot], index, fps)
                    : 0;
            OverwriteFrame(frame, &d.frame.frame);
          }
        }
        break;
      }
      case StreamResponse::kSessionEnded: {
        const v1::SessionEnded& e = read_->session_ended();
        if (e.slot() >= slots_.size()) break;
        const uint32_t slot = slots_[e.slot()];
        if (!s.MarkEndedLocked(slot)) break;
        ended_now_.push_back(
            {slot, absl::Status(static_cast<absl::StatusCode>(e.code()), e.message())});
        break;
      }
      default:
        break;
    }
    // Every session has its frames or has ended, and at least one has its frames (when all
    // ended, the server ends the call and says so).
    if (s.options.max_frames_per_session > 0 && !s.finishing && s.completed > 0 &&
        s.settled == s.n) {
      s.finishing = true;
      *finish = true;
    }
  }

  std::shared_ptr<State> state_;       // reset by the destructor only
  const std::vector<uint32_t> slots_;  // this call's slot -> the stream's
  std::vector<int> call_slot_;         // the stream's slot -> this call's, or -1
  const bool resuming_;
  // The schedule's origin for lateness if the server does not report one: it attaches every
  // session (and starts their schedules) after this, so the figure can only err late.
  const int64_t sent_ns_;
  grpc::ClientContext context_;
  // Guarded by state_->mu:
  std::deque<StreamRequest> to_write_;
  StreamRequest write_;
  bool writing_ = false;
  bool write_failed_ = false;
  bool attached_ = false;  // the server's attached_many arrived
  client::ReactorLifetime lifetime_;
  // Touched only by the reading side (one read outstanding):
  ReadArena<StreamResponse> read_arena_;
  StreamResponse* read_;  // renewed under the state's mutex
  // The frames of one read, handed to on_frame after the mutex is released; the entries (and
  // their frames' sub-messages) are reused read after read (OverwriteFrame).
  struct Delivery {
    uint32_t slot = 0;
    ReceivedFrame frame;
  };
  std::vector<Delivery> deliver_;
  std::vector<std::pair<uint32_t, absl::Status>> ended_now_;
};

void MultiStream::State::StartCall(const std::shared_ptr<State>& self) {
  Call* started = nullptr;
  {
    tdbn::MutexLock lock(&mu);
    reconnect_task = 0;
    if (done) return;
    // Finishing, or nothing left to attach: every session ended or has all its frames.
    if (finishing || settled == n) {
      Finalize(absl::OkStatus());
      return;
    }
    std::vector<uint32_t> slots;
    StreamRequest attach;
    v1::AttachMany* many = attach.mutable_attach_many();
    many->set_pack_acks(true);  // every steering message is acknowledged: share the messages
    for (int s = 0; s < n; ++s) {
      if (ended[s]) continue;  // attaching it would fail the whole call with NOT_FOUND
      slots.push_back(static_cast<uint32_t>(s));
      v1::Attach* a = many->add_sessions();
      a->set_session_id(session_ids[s]);
      a->set_pacing(options.pacing);
      a->set_max_frames_per_chunk(options.max_frames_per_chunk);
      a->set_steering_id(options.steering_ids[s]);
      if (const std::optional<int64_t> from = ResumeFromLocked(s)) a->set_from_frame(*from);
    }
    std::deque<StreamRequest> first_writes;
    first_writes.push_back(std::move(attach));
    for (size_t i = 0; i < slots.size(); ++i) {
      for (const StreamRequest& pending : unacked[slots[i]]) {
        first_writes.push_back(pending);
        first_writes.back().set_slot(static_cast<uint32_t>(i));
      }
    }
    started =
        new Call(self, std::move(slots), /*resuming=*/attempts++ > 0, std::move(first_writes));
    call = started;
  }
  started->Start();
}

void MultiStream::State::DropGoneAndStartCall(const std::shared_ptr<State>& self,
                                              const absl::Status& why) {
  std::vector<uint32_t> open;
  {
    tdbn::MutexLock lock(&mu);
    reconnect_task = 0;
    if (done) return;
    for (int s = 0; s < n; ++s) {
      if (!ended[s]) open.push_back(static_cast<uint32_t>(s));
    }
  }
  // One GetSession per open session, all in flight together under one deadline: asked one after
  // another, a hundred sessions held the timer thread (every other stream's re-attach waits
  // behind it) for a hundred round trips.
  struct Probe {
    grpc::ClientContext context;
    v1::GetSessionRequest request;
    v1::GetSessionResponse response;
    grpc::Status status;
  };
  std::deque<Probe> probes;  // stable addresses for the calls
  tdbn::Mutex probes_mu;
  tdbn::CondVar probe_done;
  size_t pending = open.size();
  const auto deadline = std::chrono::system_clock::now() + std::chrono::seconds(5);
  for (const uint32_t slot : open) {
    Probe& probe = probes.emplace_back();
    host.prepare(&probe.context);
    probe.context.set_deadline(deadline);
    probe.request.set_session_id(session_ids[slot]);
  }
  for (Probe& probe : probes) {
    host.stub->async()->GetSession(
        &probe.context, &probe.request, &probe.response,
        [&probe, &probes_mu, &probe_done, &pending](grpc::Status status) {
          tdbn::MutexLock lock(&probes_mu);
          probe.status = std::move(status);
          // Under the lock: the waiter's locals go once it sees 0.
          if (--pending == 0) probe_done.SignalAll();
        });
  }
  {
    tdbn::MutexLock lock(&probes_mu);
    while (pending > 0) probe_done.Wait(&probes_mu);
  }
  std::vector<std::pair<uint32_t, absl::Status>> gone;
  bool unanswered = false;  // the connection broke again, or the server did not answer in time
  for (size_t i = 0; i < open.size(); ++i) {
    const uint32_t slot = open[i];
    unanswered |= client::IsTransient(probes[i].status) ||
                  probes[i].status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED;
    if (probes[i].status.error_code() == grpc::StatusCode::NOT_FOUND) {
      gone.emplace_back(
          slot, absl::NotFoundError(absl::StrCat("session ", session_ids[slot],
                                                 " ended while the stream was reconnecting: ",
                                                 probes[i].status.error_message())));
    }
  }
  {
    tdbn::MutexLock lock(&mu);
    if (done) return;
    if (gone.empty() && unanswered) {
      // Nothing learnt: attach again after the backoff, which asks again if it fails NOT_FOUND.
      if (const std::optional<absl::Duration> delay = reconnect.NextDelay()) {
        ReattachAfterLocked(*delay);
        return;
      }
    }
    if (gone.empty()) {  // none is gone: the NOT_FOUND was about something else
      Finalize(
          absl::Status(why.code(), absl::StrCat("StreamMotion(attach_many): ", why.message())));
      return;
    }
    for (const auto& [slot, status] : gone) MarkEndedLocked(slot);  // open: no call runs
  }
  // No call is running: these are still one callback at a time.
  if (options.on_session_ended) {
    for (const auto& [slot, status] : gone) options.on_session_ended(slot, status);
  }
  StartCall(self);
}

absl::Status MultiStream::State::Send(uint32_t slot, StreamRequest request) {
  if (slot >= static_cast<uint32_t>(n)) {
    return absl::InvalidArgumentError(
        absl::StrCat("slot ", slot, " out of range (", n, " sessions)"));
  }
  Call::Action action;
  {
    tdbn::MutexLock lock(&mu);
    if (done) return absl::FailedPreconditionError("the stream has ended");
    if (ended[slot]) {
      return absl::FailedPreconditionError(absl::StrCat("slot ", slot, ": its session has ended"));
    }
    // Sixteen sessions' worth over the whole stream, whichever slots it is for.
    if (unacked_total >= 16 * client::kMaxUnackedSteering) {
      return client::TooMuchUnackedSteering(unacked_total);
    }
    request.set_sequence(next_sequence[slot]++);
    if (request.has_resume()) resume_sequence[slot] = request.sequence();
    unacked[slot].push_back(request);
    ++unacked_total;
    if (call != nullptr && call->CallSlot(slot) >= 0) {
      request.set_slot(static_cast<uint32_t>(call->CallSlot(slot)));
      action = call->QueueWriteLocked(std::move(request));
    }
  }
  Call::Perform(action);
  return absl::OkStatus();
}

absl::Status MultiStream::State::Finish() {
  Call::Action action;
  client::TaskTimer::TaskId reconnect = 0;
  {
    tdbn::MutexLock lock(&mu);
    finishing = true;
    if (call != nullptr) {
      action = call->CancelLocked();  // unlocked below: OnDone may run inside TryCancel
    } else {
      Finalize(absl::OkStatus());  // between calls: the pending re-attach finds it done
    }
    reconnect = reconnect_task;  // finishing: none is scheduled after this one
  }
  Call::Perform(action);
  // A re-attach still waiting is dropped; one already running finds the stream finishing.
  host.timer->Cancel(reconnect);
  tdbn::MutexLock lock(&mu);
  while (!done || live_calls > 0) cv.Wait(&mu);
  return final_status;
}

bool MultiStream::State::WaitDone(absl::Duration timeout) {
  tdbn::MutexLock lock(&mu);
  const absl::Time deadline = absl::Now() + timeout;
  while (!done) {
    const absl::Duration left = deadline - absl::Now();
    if (left <= absl::ZeroDuration()) return false;
    cv.WaitWithTimeout(&mu, left);
  }
  return true;
}

MultiStreamOptions MultiStream::State::ResumeOptions() const {
  MultiStreamOptions next = options;
  next.from_frames.assign(n, std::nullopt);
  tdbn::MutexLock lock(&mu);
  for (int s = 0; s < n; ++s) next.from_frames[s] = ResumeFromLocked(s);
  next.first_sequences = next_sequence;
  return next;
}

MultiStream::~MultiStream() { state_->Finish().IgnoreError(); }

absl::Status MultiStream::SetControl(uint32_t slot, const v1::Control& control,
                                     std::optional<int64_t> at_frame) {
  absl::StatusOr<StreamRequest> request = client::SetControlRequest(control, at_frame);
  if (!request.ok()) return request.status();
  return state_->Send(slot, *std::move(request));
}

absl::Status MultiStream::Perturb(uint32_t slot, v1::BodyPart part, int delay_frames,
                                  int duration_frames, std::optional<int64_t> at_frame) {
  absl::StatusOr<StreamRequest> request =
      client::PerturbRequest(part, delay_frames, duration_frames, at_frame);
  if (!request.ok()) return request.status();
  return state_->Send(slot, *std::move(request));
}

absl::Status MultiStream::Pause(uint32_t slot) {
  StreamRequest request;
  request.mutable_pause();
  return state_->Send(slot, std::move(request));
}

absl::Status MultiStream::Resume(uint32_t slot) {
  StreamRequest request;
  request.mutable_resume();
  return state_->Send(slot, std::move(request));
}

absl::Status MultiStream::Finish() { return state_->Finish(); }
bool MultiStream::WaitDone(absl::Duration timeout) { return state_->WaitDone(timeout); }
std::vector<StreamCounters> MultiStream::counters() const {
  tdbn::MutexLock lock(&state_->mu);
  return state_->counters;
}
v1::AttachedMany MultiStream::attached() const {
  tdbn::MutexLock lock(&state_->mu);
  return state_->attached;
}
int MultiStream::num_sessions() const { return state_->n; }
MultiStreamOptions MultiStream::ResumeOptions() const { return state_->ResumeOptions(); }

namespace internal {

std::unique_ptr<MultiStream> StartMultiStream(MultiStreamHost host,
                                              const std::vector<std::string>& session_ids,
                                              MultiStreamOptions options) {
  auto state =
      std::make_shared<MultiStream::State>(std::move(host), session_ids, std::move(options));
  state->StartCall(state);
  return std::unique_ptr<MultiStream>(new MultiStream(std::move(state)));
}

}  // namespace internal
}  // namespace tdbn
