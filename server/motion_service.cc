#include "server/motion_service.h"

#include <grpc/grpc.h>

#include <algorithm>
#include <deque>
#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "core/util/tsan_annotations.h"
#include "server/convert.h"
#include "server/frame_wire.h"
#include "server/stream_request.h"

namespace tdbn::server {
namespace {

using StreamReactorBase = grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>;

grpc::ServerUnaryReactor* Done(grpc::CallbackServerContext* ctx, const grpc::Status& status) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  reactor->Finish(status);
  return reactor;
}

grpc::Status Invalid(const std::string& field, const std::string& what) {
  return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, absl::StrCat(field, ": ", what));
}

}  // namespace

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  // The message travels in a trailer and clients refuse metadata over 8 KiB by default: a message
  // echoing a huge request value would turn the real error into RESOURCE_EXHAUSTED on the client.
  constexpr size_t kMaxMessage = 1024;
  const absl::string_view message = status.message();
  return grpc::Status(
      static_cast<grpc::StatusCode>(status.code()),
      message.size() <= kMaxMessage
          ? std::string(message)
          : absl::StrCat(message.substr(0, kMaxMessage), "... (", message.size(), " bytes)"));
}

class StreamReactor;

// What the session and the pacing loop hold of a stream; outlives the reactor, so a late
// notification after the call is done is harmless.
class StreamHandle final : public StreamSink {
 public:
  explicit StreamHandle(StreamReactor* reactor) : reactor_(reactor) {}
  void OnFramesReady() override;
  void OnSessionEnded(const absl::Status& status) override;
  // One session of an attach_many stream ended (the stream goes on with the others).
  void OnSlotEnded(uint32_t slot, const absl::Status& status);
  void CheckStall(int64_t now_ns, int64_t timeout_ns);
  void Release() {
    tdbn::MutexLock lock(&mu_);
    reactor_ = nullptr;
  }

 private:
  tdbn::Mutex mu_;
  StreamReactor* reactor_ ABSL_GUARDED_BY(mu_);
};

// What a session of an attach_many stream holds: its own identity (the session tells sinks apart
// by pointer) in front of the stream's one handle.
class SlotSink final : public StreamSink {
 public:
  SlotSink(std::shared_ptr<StreamHandle> handle, uint32_t slot)
      : handle_(std::move(handle)), slot_(slot) {}
  void OnFramesReady() override { handle_->OnFramesReady(); }
  void OnSessionEnded(const absl::Status& status) override { handle_->OnSlotEnded(slot_, status); }

 private:
  const std::shared_ptr<StreamHandle> handle_;
  const uint32_t slot_;
};

// Frames per attach_many message: at ~350 bytes a frame, 2048 keep a message far below the 4 MiB
// clients accept by default.
constexpr int kMaxFramesPerMessage = 2048;
// Acks per ack_many message (~12 bytes each): one steer_many's worth.
constexpr int kMaxAcksPerMessage = kMaxSteeringPerMessage;
// Replies (acks, session_ended) queued for a client that steers faster than it reads: at this
// many the stream stops reading until the writes have taken the queue below it, so flow control
// holds the client's messages back instead of the server's memory holding their acks. One
// steer_many's acks more may queue past it (the read that crossed it).
constexpr size_t kMaxQueuedReplies = kMaxSteeringPerMessage;

class StreamReactor final : public StreamReactorBase {
 public:
  StreamReactor(MotionServiceImpl* service, grpc::CallbackServerContext* ctx)
      : service_(service), ctx_(ctx), handle_(std::make_shared<StreamHandle>(this)) {
    grpc::Status status = service_->CheckCall(ctx);
    if (status.ok() && !service_->Register(handle_)) {
      status = grpc::Status(grpc::StatusCode::UNAVAILABLE, "server shutting down");
    }
    registered_ = status.ok();
    if (!status.ok()) {
      tdbn::MutexLock lock(&mu_);
      FinishLocked(status);
      return;
    }
    TDBN_HAPPENS_BEFORE(this);
    StartRead(&request_bytes_);
  }

  // gRPC hands the reactor from the thread that called Start*/Finish to the one that runs the
  // reaction through its own (uninstrumented) queues: each reaction acquires what was released
  // before those calls, and releases on return for OnDone (core/util/tsan_annotations.h).
  void OnReadDone(bool ok) override {
    TDBN_TSAN_REACTION(this);
    if (!ok) {
      // The client half-closed. Before the attach that leaves the stream with nothing to do: end
      // it rather than wait for the client's deadline. After it: no more control messages;
      // frames keep flowing until cancel. (Unparsable messages arrive as bytes: see below.)
      if (sessions_.empty()) {
        tdbn::MutexLock lock(&mu_);
        FinishLocked(Invalid("attach", "the stream ended before an attach message"));
      }
      return;
    }
    grpc::Status status;
    if (!grpc::SerializationTraits<v1::StreamMotionRequest>::Deserialize(&request_bytes_, &request_)
             .ok()) {
      status = Invalid("request", "not a valid tdbn.v1.StreamMotionRequest message");
    } else {
      status = sessions_.empty() ? HandleAttach() : HandleControl();
    }
    const grpc::ByteBuffer* write;
    {
      tdbn::MutexLock lock(&mu_);
      if (!status.ok()) {
        // The acks of the requests before the failing one are written first: they were applied.
        FinishAfterRepliesLocked(status);
        write = PrepareWriteLocked();
      } else {
        if (finished_) return;
        write = PrepareWriteLocked();
        if (pending_.size() < kMaxQueuedReplies) {
          TDBN_HAPPENS_BEFORE(this);
          StartRead(&request_bytes_);
        } else {
          reads_held_ = true;  // the write pump reads again (ReadAgainIfHeldLocked)
        }
      }
    }
    PumpWrites(write);
  }

  void OnWriteDone(bool ok) override {
    TDBN_TSAN_REACTION(this);
    const grpc::ByteBuffer* write;
    {
      tdbn::MutexLock lock(&mu_);
      writing_ = false;
      last_write_ok_ = ok;
      ++writes_done_;
      // The thread that started this write has not yet returned from StartWrite: it does what
      // follows (see PumpWrites), so the message is not touched while it may still be in use.
      if (starting_) return;
      write = AfterWriteLocked();
    }
    PumpWrites(write);
  }

  // The client went away (cancelled, deadline, connection lost). With no write outstanding nothing
  // else would complete the call, so finish it here; the session stays resumable.
  void OnCancel() override {
    TDBN_TSAN_REACTION(this);
    tdbn::MutexLock lock(&mu_);
    FinishLocked(grpc::Status(grpc::StatusCode::CANCELLED, "stream cancelled"));
  }

  void OnDone() override {
    TDBN_HAPPENS_AFTER(this);
    handle_->Release();
    const int64_t now = MonotonicNowNs();
    for (size_t slot = 0; slot < sessions_.size(); ++slot) {
      Session& session = *sessions_[slot];
      const bool was_attached = session.attached();
      session.Detach(sinks_[slot].get(), now);
      if (was_attached && !session.closed()) {
        service_->registry()->LogEvent(session, "detach",
                                       absl::StrCat("next_frame=", session.Info(0).next_frame()));
      }
    }
    if (registered_) service_->Unregister(handle_);
    // gRPC's Server::Shutdown returns only after every reactor's OnDone has (TdbnServer::Shutdown
    // acquires this), through gRPC's own synchronisation, which TSan cannot see.
    TDBN_HAPPENS_BEFORE(service_);
    delete this;
  }

  // From the handle (any thread).
  void FramesReady() {
    const grpc::ByteBuffer* write;
    {
      tdbn::MutexLock lock(&mu_);
      write = PrepareWriteLocked();
    }
    PumpWrites(write);
  }
  void End(const grpc::Status& status) {
    tdbn::MutexLock lock(&mu_);
    FinishLocked(status);
  }
  void SlotEnded(uint32_t slot, const absl::Status& status) {
    const grpc::ByteBuffer* write;
    {
      tdbn::MutexLock lock(&mu_);
      if (finished_) return;
      if (sessions_.empty()) {
        // Ended while the attach_many was still attaching the later sessions: reported right
        // after the attach reply (CommitAttach).
        ended_before_commit_.emplace_back(slot, status);
        return;
      }
      SlotEndedLocked(slot, status);
      write = PrepareWriteLocked();
    }
    PumpWrites(write);
  }
  // From the stall watchdog, every period: ends the stream if the same write has been outstanding
  // since a check at least `timeout_ns` ago. A write held back by flow control never completes on
  // its own, so the call is cancelled with the status, which gRPC sends ahead of the queued data.
  void CheckStall(int64_t now_ns, int64_t timeout_ns) {
    {
      tdbn::MutexLock lock(&mu_);
      if (!writing_ || finished_) {
        stall_since_ns_ = -1;
        return;
      }
      if (stall_since_ns_ < 0 || stall_writes_done_ != writes_done_) {
        stall_since_ns_ = now_ns;
        stall_writes_done_ = writes_done_;
        return;
      }
      if (now_ns - stall_since_ns_ < timeout_ns) return;
      const std::string message =
          absl::StrCat("stream stalled: no write completed for ",
                       absl::FormatDuration(absl::Trunc(absl::Nanoseconds(now_ns - stall_since_ns_),
                                                        absl::Milliseconds(100))),
                       " (the client stopped reading; --stall_timeout ",
                       absl::FormatDuration(absl::Nanoseconds(timeout_ns)),
                       "); the session stays open: re-attach to resume");
      finished_ = true;
      pending_finish_ = grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, message);
      stall_message_ = message;
    }
    // The caller (StreamHandle) holds its lock, so this reactor is not deleted meanwhile.
    TDBN_HAPPENS_BEFORE(this);
    grpc_call_cancel_with_status(ctx_->c_call(), GRPC_STATUS_DEADLINE_EXCEEDED,
                                 stall_message_.c_str(), nullptr);
    for (const auto& session : sessions_) {
      service_->registry()->LogEvent(*session, "stall",
                                     absl::StrCat("next_frame=", session->Info(0).next_frame()));
    }
  }

 private:
  struct AttachedSession {
    std::shared_ptr<Session> session;
    int chunk = 1;
    v1::Attached wire;
  };

  grpc::Status HandleAttach() {
    if (absl::Status s = ValidateAttachMessage(request_); !s.ok()) return ToGrpcStatus(s);
    if (request_.kind_case() == v1::StreamMotionRequest::kAttachMany) return HandleAttachMany();
    absl::StatusOr<AttachedSession> attached =
        AttachOne(request_.attach(), "attach", handle_, MonotonicNowNs());
    if (!attached.ok()) return ToGrpcStatus(attached.status());
    v1::StreamMotionResponse response;
    *response.mutable_attached() = attached->wire;
    std::vector<AttachedSession> one;
    one.push_back(*std::move(attached));
    CommitAttach(std::move(response), std::move(one), {handle_}, /*multi=*/false);
    return grpc::Status::OK;  // the session wakes the pacing loop itself (SessionWakeups)
  }

  grpc::Status HandleAttachMany() {
    const v1::AttachMany& many = request_.attach_many();
    const int n = many.sessions_size();  // 1..kMaxSessionsPerStream, distinct (validated)
    // All at the same instant: sessions attached together share their REALTIME schedule, so the
    // pacing loop steps them in one batch and this stream sends them in one message per tick.
    const int64_t now = MonotonicNowNs();
    std::vector<AttachedSession> attached;
    std::vector<std::shared_ptr<StreamSink>> sinks;
    attached.reserve(n);
    for (int i = 0; i < n; ++i) {
      auto sink = std::make_shared<SlotSink>(handle_, static_cast<uint32_t>(i));
      absl::StatusOr<AttachedSession> one =
          AttachOne(many.sessions(i), absl::StrCat("attach_many.sessions[", i, "]"), sink, now);
      if (!one.ok()) {
        for (size_t j = 0; j < attached.size(); ++j)
          attached[j].session->Detach(sinks[j].get(), now);
        return ToGrpcStatus(one.status());
      }
      attached.push_back(*std::move(one));
      sinks.push_back(std::move(sink));
    }
    v1::StreamMotionResponse response;
    for (const AttachedSession& a : attached) {
      *response.mutable_attached_many()->add_sessions() = a.wire;
    }
    CommitAttach(std::move(response), std::move(attached), std::move(sinks), /*multi=*/true);
    return grpc::Status::OK;
  }

  // Makes the attached sessions the stream's slots, with the reply queued first, under mu_ (the
  // write pump reads them from then on), and logs each attach.
  void CommitAttach(v1::StreamMotionResponse reply, std::vector<AttachedSession> attached,
                    std::vector<std::shared_ptr<StreamSink>> sinks, bool multi) {
    {
      tdbn::MutexLock lock(&mu_);
      pending_.push_back(std::move(reply));
      for (const AttachedSession& a : attached) {
        sessions_.push_back(a.session);
        chunks_.push_back(a.chunk);
      }
      sinks_ = std::move(sinks);
      slot_ended_.assign(attached.size(), false);
      multi_ = multi;
      pack_acks_ = multi && request_.attach_many().pack_acks();
      for (const auto& [slot, status] : ended_before_commit_) SlotEndedLocked(slot, status);
      ended_before_commit_.clear();
    }
    for (const AttachedSession& a : attached) LogAttach(*a.session, a.wire.first_frame());
  }

  // Queues slot `slot`'s session_ended (once); after the last slot's the stream ends OK.
  void SlotEndedLocked(uint32_t slot, const absl::Status& status)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (finished_ || slot >= slot_ended_.size() || slot_ended_[slot]) return;
    slot_ended_[slot] = true;
    const grpc::Status wire = ToGrpcStatus(status);
    v1::StreamMotionResponse response;
    v1::SessionEnded* ended = response.mutable_session_ended();
    ended->set_slot(slot);
    ended->set_code(static_cast<int32_t>(wire.error_code()));
    ended->set_message(wire.error_message());
    pending_.push_back(std::move(response));
    if (std::find(slot_ended_.begin(), slot_ended_.end(), false) == slot_ended_.end()) {
      FinishAfterRepliesLocked(grpc::Status::OK);  // every session has ended
    }
  }

  // Attaches `sink` to the session of one (validated) Attach; `field` names it in errors. The
  // session moves to the pacing loop for its pacing (SessionRegistry::ShardFor): REALTIME ones all
  // to loop 0, so that sessions attached together are stepped in one batch and sent in one
  // message per tick; AS_FAST_AS_READ ones, even of one call, to the fast loops in turn.
  absl::StatusOr<AttachedSession> AttachOne(const v1::Attach& attach, const std::string& field,
                                            std::shared_ptr<StreamSink> sink, int64_t now) {
    absl::StatusOr<std::shared_ptr<Session>> session =
        service_->registry()->Get(attach.session_id());
    if (!session.ok()) {
      return absl::Status(session.status().code(),
                          absl::StrCat(field, ": ", session.status().message()));
    }
    Session::AttachOptions options;
    if (attach.has_from_frame()) options.from_frame = attach.from_frame();
    options.pacing = attach.pacing();
    options.shard = service_->registry()->ShardFor(attach.pacing());
    options.steering_id = attach.steering_id();
    options.max_frames_per_chunk =
        static_cast<int>(std::min<uint32_t>(attach.max_frames_per_chunk(), 1 << 20));
    absl::StatusOr<Session::Attachment> attachment =
        (*session)->Attach(std::move(sink), options, now);
    if (!attachment.ok()) {
      return absl::Status(attachment.status().code(),
                          absl::StrCat(field, ": ", attachment.status().message()));
    }
    if (attachment->displaced != nullptr) {
      service_->registry()->LogEvent(**session, "replaced",
                                     "the attached stream's client attached again");
      attachment->displaced->OnSessionEnded(absl::AbortedError(absl::StrCat(
          "session ", attach.session_id(),
          ": attached again by this stream's client (same attach.steering_id) on another call")));
    }
    AttachedSession out;
    out.session = *std::move(session);
    out.chunk = attachment->max_frames_per_chunk;
    *out.wire.mutable_session() = attachment->info;
    out.wire.set_first_frame(attachment->first_frame);
    out.wire.set_max_frames_per_chunk(out.chunk);
    out.wire.set_fps(out.session->model().fps);
    if (attachment->first_frame_due_ns != 0) {
      out.wire.set_first_frame_due_unix_ns(attachment->first_frame_due_ns + wall_minus_mono_ns_);
    }
    return out;
  }

  void LogAttach(const Session& session, int64_t first_frame) {
    service_->registry()->LogEvent(
        session, "attach",
        absl::StrCat("from_frame=", first_frame, " pacing=",
                     v1::Pacing_Name(session.Info(0).pacing()), multi_ ? " (attach_many)" : ""));
  }

  grpc::Status HandleControl() {
    if (absl::Status s = SteeringRequests(request_, &steering_); !s.ok()) return ToGrpcStatus(s);
    const int64_t now = MonotonicNowNs();
    grpc::Status status;
    for (size_t i = 0; i < steering_.size() && status.ok(); ++i) {
      status = HandleSteering(*steering_[i], static_cast<int>(i), now);
    }
    // The acks of one message become writable together (those before a failing request too: they
    // are written before the stream ends), so with pack_acks a steer_many's acks go as one
    // ack_many whatever the write pump is doing.
    if (!acks_.empty()) {
      tdbn::MutexLock lock(&mu_);
      for (v1::StreamMotionResponse& ack : acks_) pending_.push_back(std::move(ack));
    }
    acks_.clear();
    return status;
  }

  // One steering request (set_control, perturb, pause or resume: SteeringRequests checked),
  // the `index`th of request_.
  grpc::Status HandleSteering(const v1::StreamMotionRequest& request, int index, int64_t now) {
    const uint32_t slot = request.slot();
    if (slot >= sessions_.size()) {
      return Invalid(absl::StrCat(SteeringField(request_, index), "slot"),
                     multi_ ? absl::StrCat("must be below ", sessions_.size(), ", got ", slot)
                            : absl::StrCat("must be 0 on a single-session stream, got ", slot));
    }
    {
      // Not an error: the client may have sent it before its session_ended arrived, which is
      // already queued ahead of anything this request could answer.
      tdbn::MutexLock lock(&mu_);
      if (slot_ended_[slot]) return grpc::Status::OK;
    }
    Session& session = *sessions_[slot];
    const std::optional<int64_t> at_frame = AtFrame(request);
    if (!session.ClaimSteering(request.sequence())) {
      QueueAck(request, slot, at_frame.value_or(0), /*duplicate=*/true);
      return grpc::Status::OK;
    }
    absl::StatusOr<int64_t> applies;
    switch (request.kind_case()) {
      case v1::StreamMotionRequest::kSetControl:
        applies = session.SetControl(request.set_control(), "set_control", now, at_frame);
        break;
      case v1::StreamMotionRequest::kPerturb:
        applies = session.Perturb(request.perturb(), "perturb", now, at_frame);
        break;
      case v1::StreamMotionRequest::kPause:
        applies = session.Pause(now);
        break;
      case v1::StreamMotionRequest::kResume:
        applies = session.Resume(now);
        break;
      default:  // SteeringRequests lets nothing else through
        return grpc::Status(grpc::StatusCode::INTERNAL, "unexpected steering request");
    }
    if (!applies.ok()) {
      session.UnclaimSteering(request.sequence());
      // Closed since the check above (CloseSession, shutdown): its session_ended follows, so, as
      // there, not an error that would end the other slots' stream.
      if (session.closed()) return grpc::Status::OK;
      return ToGrpcStatus(WithSteeringField(request_, index, applies.status()));
    }
    QueueAck(request, slot, *applies, /*duplicate=*/false);
    return grpc::Status::OK;
  }

  // An Ack for `request` if it asked for one (a sequence), queued by HandleControl.
  void QueueAck(const v1::StreamMotionRequest& request, uint32_t slot, int64_t applies_from,
                bool duplicate) {
    if (request.sequence() == 0) return;
    v1::Ack* ack = acks_.emplace_back().mutable_ack();
    ack->set_sequence(request.sequence());
    ack->set_applies_from_frame(applies_from);
    if (multi_) ack->set_slot(slot);
    ack->set_duplicate(duplicate);
  }

  // Writes are started outside mu_: gRPC may complete a write (OnWriteDone on another thread)
  // before StartWrite returns, and with mu_ held across StartWrite that thread waited for the lock
  // on every frame. Whoever starts a write sets writing_ (until OnWriteDone) and starting_ (until
  // StartWrite returns); a completion that comes while starting_ leaves the follow-up (the next
  // write, a deferred Finish) to the starting thread, so a message is only ever changed under mu_
  // after the thread that wrote it is done with it, which ThreadSanitizer can see.
  void PumpWrites(const grpc::ByteBuffer* write) ABSL_LOCKS_EXCLUDED(mu_) {
    while (write != nullptr) {
      TDBN_HAPPENS_BEFORE(this);
      StartWrite(write);
      tdbn::MutexLock lock(&mu_);
      starting_ = false;
      if (writing_) return;  // OnWriteDone will follow up
      write = AfterWriteLocked();
    }
  }

  // After a write completed (last_write_ok_): a deferred Finish, or the next write.
  const grpc::ByteBuffer* AfterWriteLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    // A Finish deferred behind this write must be issued whether or not the write succeeded:
    // otherwise the call never completes and Server::Shutdown waits for it forever.
    if (pending_finish_.has_value()) {
      TDBN_HAPPENS_BEFORE(this);
      Finish(*pending_finish_);
      pending_finish_.reset();
      return nullptr;
    }
    if (!last_write_ok_) {
      FinishLocked(grpc::Status(grpc::StatusCode::UNAVAILABLE, "write failed"));
      return nullptr;
    }
    return PrepareWriteLocked();
  }

  // The next message to write, if any and no write is outstanding (sets writing_ and starting_:
  // the caller passes it to PumpWrites after releasing mu_).
  const grpc::ByteBuffer* PrepareWriteLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (writing_ || starting_ || finished_) return nullptr;
    if (finish_after_replies_.has_value()) {
      if (pending_.empty()) {
        FinishLocked(*finish_after_replies_);
        return nullptr;
      }
      frames_turn_ = false;  // the stream is ending: its frames are not wanted
    }
    // Replies (acks, session_ended) and frames take turns: a burst of control messages (a game
    // steering all of an attach_many stream's sessions at once) would otherwise hold the frames
    // back behind one write per ack. The attach reply is queued before any frame can be taken,
    // so it is still the first message.
    if (frames_turn_ && !sessions_.empty()) {
      frames_turn_ = false;
      if (const grpc::ByteBuffer* frames = PrepareFramesLocked()) return frames;
    }
    if (!pending_.empty()) {
      frames_turn_ = true;
      if (pack_acks_ && pending_.front().has_ack()) PackAcksLocked();
      bool own_buffer;
      write_bytes_.Clear();  // Serialize wants an empty buffer
      const grpc::Status s = grpc::SerializationTraits<v1::StreamMotionResponse>::Serialize(
          pending_.front(), &write_bytes_, &own_buffer);
      pending_.pop_front();
      if (!s.ok()) {  // a message of ours that protobuf cannot encode: a bug, not the client's
        FinishLocked(grpc::Status(grpc::StatusCode::INTERNAL, s.error_message()));
        return nullptr;
      }
      ReadAgainIfHeldLocked();
      return StartingLocked();
    }
    if (sessions_.empty() || finish_after_replies_.has_value()) return nullptr;
    return PrepareFramesLocked();
  }

  // The acks at the front of pending_ (all that queued behind the last write, up to
  // kMaxAcksPerMessage) become one ack_many at its front.
  void PackAcksLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    v1::StreamMotionResponse packed;
    auto* acks = packed.mutable_ack_many()->mutable_acks();
    while (!pending_.empty() && pending_.front().has_ack() && acks->size() < kMaxAcksPerMessage) {
      acks->Add(std::move(*pending_.front().mutable_ack()));
      pending_.pop_front();
    }
    pending_.push_front(std::move(packed));
  }

  const grpc::ByteBuffer* PrepareFramesLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (multi_) return PrepareSessionFramesLocked();
    Session& session = *sessions_[0];
    // No frames waiting (the usual case after a REALTIME write): don't contend for the session's
    // lock, which the pacing loop holds while it steps a batch.
    if (!session.HasFramesToTake()) return nullptr;
    // Taking frames wakes the pacing loop if the outbox was full (Session::TakeFrames).
    taken_.clear();
    if (session.TakeFrames(handle_.get(), chunks_[0], &taken_) == 0) return nullptr;
    wire_.clear();  // keeps its capacity: a steady stream allocates nothing here
    AppendFrameChunkResponse(taken_, session.last_lag_ms(), &wire_);
    return FramesWriteLocked();
  }

  // attach_many: one message with every session's ready frames, at most kMaxFramesPerMessage,
  // starting where the previous message stopped so that no session waits behind the others.
  const grpc::ByteBuffer* PrepareSessionFramesLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    const size_t n = sessions_.size();
    taken_.clear();
    ranges_.clear();
    size_t visited = 0;
    for (; visited < n && taken_.size() < kMaxFramesPerMessage; ++visited) {
      const size_t slot = (next_slot_ + visited) % n;
      if (slot_ended_[slot]) continue;
      Session& session = *sessions_[slot];
      if (!session.HasFramesToTake()) continue;
      const size_t begin = taken_.size();
      const int room = static_cast<int>(kMaxFramesPerMessage - begin);
      if (session.TakeFrames(sinks_[slot].get(), std::min(chunks_[slot], room), &taken_) == 0) {
        continue;
      }
      ranges_.push_back({static_cast<uint32_t>(slot), session.last_lag_ms(), begin, taken_.size()});
    }
    next_slot_ = (next_slot_ + visited) % n;
    if (ranges_.empty()) return nullptr;
    wire_.clear();
    AppendSessionFramesResponse(ranges_, taken_, &wire_);
    return FramesWriteLocked();
  }

  // wire_ as the message to write; the frames go back to their sessions for reuse.
  const grpc::ByteBuffer* FramesWriteLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    taken_.clear();
    grpc::Slice slice(wire_);  // a copy: gRPC may keep the slice after the write completes
    write_bytes_ = grpc::ByteBuffer(&slice, 1);
    return StartingLocked();
  }

  const grpc::ByteBuffer* StartingLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    writing_ = true;
    starting_ = true;
    return &write_bytes_;
  }

  // Reads held back by a full reply queue (OnReadDone) go on once the writes have taken it below
  // the limit.
  void ReadAgainIfHeldLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (!reads_held_ || pending_.size() >= kMaxQueuedReplies || finish_after_replies_) return;
    reads_held_ = false;
    TDBN_HAPPENS_BEFORE(this);
    StartRead(&request_bytes_);
  }

  // Ends the stream with `status` once the replies already queued are written (no more frames);
  // the caller pumps the writes (PrepareWriteLocked).
  void FinishAfterRepliesLocked(const grpc::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (!finished_ && !finish_after_replies_.has_value()) finish_after_replies_ = status;
  }

  void FinishLocked(const grpc::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (finished_) return;
    finished_ = true;
    if (writing_ || starting_) {  // a write still to complete, or its starter not yet back
      pending_finish_ = status;
    } else {
      TDBN_HAPPENS_BEFORE(this);
      Finish(status);
    }
  }

  MotionServiceImpl* const service_;
  grpc::CallbackServerContext* const ctx_;
  // Converts this stream's schedule to the wall clock (Attached.first_frame_due_unix_ns): one
  // offset for all its sessions, so sessions attached together report the same due time.
  const int64_t wall_minus_mono_ns_ = WallNowUnixNs() - MonotonicNowNs();
  const std::shared_ptr<StreamHandle> handle_;
  bool registered_ = false;
  grpc::ByteBuffer request_bytes_;                        // reads are sequential: one outstanding
  v1::StreamMotionRequest request_;                       // request_bytes_ parsed
  std::vector<const v1::StreamMotionRequest*> steering_;  // request_'s, by HandleControl
  std::vector<v1::StreamMotionResponse> acks_;            // HandleControl's, until it queues them
  // Set once, under mu_, by the attach (the first read): one entry per slot (one for `attach`).
  // Only the reading thread writes them, so it reads them unlocked.
  std::vector<std::shared_ptr<Session>> sessions_;
  std::vector<std::shared_ptr<StreamSink>> sinks_;  // handle_ itself for a single attach
  std::vector<int> chunks_;
  bool multi_ = false;
  bool pack_acks_ ABSL_GUARDED_BY(mu_) = false;  // AttachMany.pack_acks

  tdbn::Mutex mu_;
  grpc::ByteBuffer write_bytes_ ABSL_GUARDED_BY(mu_);  // the one write outstanding
  std::string wire_ ABSL_GUARDED_BY(mu_);              // a frames message being assembled
  std::vector<SlotRange> ranges_ ABSL_GUARDED_BY(mu_);
  std::vector<bool> slot_ended_ ABSL_GUARDED_BY(mu_);
  size_t next_slot_ ABSL_GUARDED_BY(mu_) = 0;
  std::vector<SharedFrame> taken_ ABSL_GUARDED_BY(mu_);
  std::deque<v1::StreamMotionResponse> pending_ ABSL_GUARDED_BY(mu_);  // attached, acks
  bool frames_turn_ ABSL_GUARDED_BY(mu_) = false;  // the last write was from pending_
  bool writing_ ABSL_GUARDED_BY(mu_) = false;      // a write started and not completed
  bool starting_ ABSL_GUARDED_BY(mu_) = false;     // a thread is in (or about to call) StartWrite
  bool last_write_ok_ ABSL_GUARDED_BY(mu_) = true;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
  std::optional<grpc::Status> pending_finish_ ABSL_GUARDED_BY(mu_);
  // The stream ends with this once pending_ is written (FinishAfterRepliesLocked).
  std::optional<grpc::Status> finish_after_replies_ ABSL_GUARDED_BY(mu_);
  bool reads_held_ ABSL_GUARDED_BY(mu_) = false;  // no read outstanding: pending_ is full
  // attach_many slots whose session ended before CommitAttach, with why.
  std::vector<std::pair<uint32_t, absl::Status>> ended_before_commit_ ABSL_GUARDED_BY(mu_);
  int64_t writes_done_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t stall_since_ns_ ABSL_GUARDED_BY(mu_) = -1;  // first check that saw the write pending
  int64_t stall_writes_done_ ABSL_GUARDED_BY(mu_) = 0;
  std::string stall_message_;  // written once, by the watchdog, before it cancels the call
};

void StreamHandle::OnFramesReady() {
  tdbn::MutexLock lock(&mu_);
  if (reactor_ != nullptr) reactor_->FramesReady();
}

void StreamHandle::OnSessionEnded(const absl::Status& status) {
  tdbn::MutexLock lock(&mu_);
  if (reactor_ != nullptr) reactor_->End(ToGrpcStatus(status));
}

void StreamHandle::OnSlotEnded(uint32_t slot, const absl::Status& status) {
  tdbn::MutexLock lock(&mu_);
  if (reactor_ != nullptr) reactor_->SlotEnded(slot, status);
}

void StreamHandle::CheckStall(int64_t now_ns, int64_t timeout_ns) {
  tdbn::MutexLock lock(&mu_);
  if (reactor_ != nullptr) reactor_->CheckStall(now_ns, timeout_ns);
}

MotionServiceImpl::MotionServiceImpl(const ModelRepository* models, SessionRegistry* registry,
                                     std::string auth_token)
    : models_(models),
      registry_(registry),
      auth_token_(std::move(auth_token)),
      start_ns_(MonotonicNowNs()) {}

grpc::Status MotionServiceImpl::CheckCall(grpc::CallbackServerContext* ctx) const {
  {
    tdbn::MutexLock lock(&mu_);
    if (shutting_down_) return grpc::Status(grpc::StatusCode::UNAVAILABLE, "server shutting down");
  }
  if (auth_token_.empty()) return grpc::Status::OK;
  const auto& md = ctx->client_metadata();
  auto it = md.find("authorization");
  if (it == md.end()) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "missing authorization metadata");
  }
  const absl::string_view value(it->second.data(), it->second.size());
  // The scheme is case-insensitive (RFC 7235: "bearer" is "Bearer"); the token is not.
  constexpr absl::string_view kScheme = "Bearer ";
  if (value.size() < kScheme.size() ||
      !absl::EqualsIgnoreCase(value.substr(0, kScheme.size()), kScheme)) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                        "authorization metadata is not 'Bearer <token>'");
  }
  const absl::string_view got = value.substr(kScheme.size());
  const std::string& expected = auth_token_;
  // Constant-time comparison: the token must not leak through timing.
  unsigned diff = got.size() != expected.size();
  for (size_t i = 0; i < expected.size(); ++i) {
    diff |= static_cast<unsigned>(expected[i]) ^ static_cast<unsigned>(i < got.size() ? got[i] : 0);
  }
  if (diff != 0) return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "invalid bearer token");
  return grpc::Status::OK;
}

MotionServiceImpl::~MotionServiceImpl() {
  {
    tdbn::MutexLock lock(&watchdog_mu_);
    watchdog_stop_ = true;
  }
  watchdog_wake_.SignalAll();
  if (watchdog_.joinable()) watchdog_.join();
}

void MotionServiceImpl::StartStallWatchdog(absl::Duration timeout) {
  if (timeout <= absl::ZeroDuration() || watchdog_.joinable()) return;
  watchdog_ = std::thread([this, ns = absl::ToInt64Nanoseconds(timeout)] { RunStallWatchdog(ns); });
}

void MotionServiceImpl::RunStallWatchdog(int64_t timeout_ns) {
  const absl::Duration period =
      std::clamp(absl::Nanoseconds(timeout_ns / 4), absl::Milliseconds(10), absl::Seconds(1));
  while (true) {
    {
      tdbn::MutexLock lock(&watchdog_mu_);
      if (!watchdog_stop_) watchdog_wake_.WaitWithTimeout(&watchdog_mu_, period);
      if (watchdog_stop_) return;
    }
    std::set<std::shared_ptr<StreamHandle>> streams;
    {
      tdbn::MutexLock lock(&mu_);
      streams = streams_;
    }
    const int64_t now = MonotonicNowNs();
    for (const auto& h : streams) h->CheckStall(now, timeout_ns);
  }
}

bool MotionServiceImpl::Register(const std::shared_ptr<StreamHandle>& handle) {
  tdbn::MutexLock lock(&mu_);
  if (shutting_down_) return false;
  streams_.insert(handle);
  return true;
}

void MotionServiceImpl::Unregister(const std::shared_ptr<StreamHandle>& handle) {
  tdbn::MutexLock lock(&mu_);
  streams_.erase(handle);
}

void MotionServiceImpl::BeginShutdown() {
  std::set<std::shared_ptr<StreamHandle>> streams;
  {
    tdbn::MutexLock lock(&mu_);
    shutting_down_ = true;
    streams = streams_;
  }
  const absl::Status status = absl::UnavailableError("server shutting down");
  // Streams first: an attach_many stream whose sessions were closed first would end as a stream
  // whose sessions all ended (OK), not as one the server cut (UNAVAILABLE, worth retrying).
  for (const auto& h : streams) h->OnSessionEnded(status);  // also streams not yet attached
  registry_->Shutdown(status);
}

template <class Request, class Response>
grpc::ServerUnaryReactor* MotionServiceImpl::Unary(grpc::CallbackServerContext* ctx,
                                                   const grpc::ByteBuffer* raw_request,
                                                   grpc::ByteBuffer* raw_response,
                                                   Handler<Request, Response> handler) {
  grpc::Status status = CheckCall(ctx);
  if (status.ok()) {
    Request request;
    Response response;
    grpc::ByteBuffer bytes(*raw_request);  // Deserialize consumes its buffer
    if (!grpc::SerializationTraits<Request>::Deserialize(&bytes, &request).ok()) {
      status = Invalid("request", absl::StrCat("not a valid ", request.GetTypeName(), " message (",
                                               raw_request->Length(), " bytes)"));
    } else {
      status = (this->*handler)(ctx, &request, &response);
      bool own_buffer;
      if (status.ok()) {
        status =
            grpc::SerializationTraits<Response>::Serialize(response, raw_response, &own_buffer);
      }
    }
  }
  return Done(ctx, status);
}

grpc::ServerUnaryReactor* MotionServiceImpl::ListModels(grpc::CallbackServerContext* ctx,
                                                        const grpc::ByteBuffer* request,
                                                        grpc::ByteBuffer* response) {
  return Unary(ctx, request, response, &MotionServiceImpl::HandleListModels);
}

grpc::Status MotionServiceImpl::HandleListModels(grpc::CallbackServerContext*,
                                                 const v1::ListModelsRequest*,
                                                 v1::ListModelsResponse* resp) {
  for (const auto& [name, model] : models_->List()) *resp->add_models() = ToModelInfo(name, *model);
  return grpc::Status::OK;
}

grpc::ServerUnaryReactor* MotionServiceImpl::GetModel(grpc::CallbackServerContext* ctx,
                                                      const grpc::ByteBuffer* request,
                                                      grpc::ByteBuffer* response) {
  return Unary(ctx, request, response, &MotionServiceImpl::HandleGetModel);
}

grpc::Status MotionServiceImpl::HandleGetModel(grpc::CallbackServerContext*,
                                               const v1::GetModelRequest* req,
                                               v1::GetModelResponse* resp) {
  absl::StatusOr<std::shared_ptr<const model::Model>> m = models_->Get(req->model());
  if (!m.ok()) return ToGrpcStatus(m.status());
  *resp->mutable_model() = ToModelInfo(req->model(), **m);
  return grpc::Status::OK;
}

grpc::ServerUnaryReactor* MotionServiceImpl::CreateSession(grpc::CallbackServerContext* ctx,
                                                           const grpc::ByteBuffer* request,
                                                           grpc::ByteBuffer* response) {
  return Unary(ctx, request, response, &MotionServiceImpl::HandleCreateSession);
}

grpc::Status MotionServiceImpl::HandleCreateSession(grpc::CallbackServerContext*,
                                                    const v1::CreateSessionRequest* req,
                                                    v1::CreateSessionResponse* resp) {
  const int64_t now = MonotonicNowNs();
  absl::StatusOr<std::shared_ptr<Session>> session = registry_->Create(*req, now);
  if (!session.ok()) return ToGrpcStatus(session.status());
  resp->set_session_id((*session)->id());
  *resp->mutable_session() = (*session)->Info(now);
  return grpc::Status::OK;
}

grpc::ServerUnaryReactor* MotionServiceImpl::GetSession(grpc::CallbackServerContext* ctx,
                                                        const grpc::ByteBuffer* request,
                                                        grpc::ByteBuffer* response) {
  return Unary(ctx, request, response, &MotionServiceImpl::HandleGetSession);
}

grpc::Status MotionServiceImpl::HandleGetSession(grpc::CallbackServerContext*,
                                                 const v1::GetSessionRequest* req,
                                                 v1::GetSessionResponse* resp) {
  absl::StatusOr<std::shared_ptr<Session>> session = registry_->Get(req->session_id());
  if (!session.ok()) return ToGrpcStatus(session.status());
  *resp->mutable_session() = (*session)->Info(MonotonicNowNs());
  return grpc::Status::OK;
}

grpc::ServerUnaryReactor* MotionServiceImpl::CloseSession(grpc::CallbackServerContext* ctx,
                                                          const grpc::ByteBuffer* request,
                                                          grpc::ByteBuffer* response) {
  return Unary(ctx, request, response, &MotionServiceImpl::HandleCloseSession);
}

grpc::Status MotionServiceImpl::HandleCloseSession(grpc::CallbackServerContext*,
                                                   const v1::CloseSessionRequest* req,
                                                   v1::CloseSessionResponse* resp) {
  absl::StatusOr<int64_t> frames = registry_->Close(req->session_id());
  if (!frames.ok()) return ToGrpcStatus(frames.status());
  resp->set_frames_generated(*frames);
  return grpc::Status::OK;
}

grpc::ServerUnaryReactor* MotionServiceImpl::UpdateControl(grpc::CallbackServerContext* ctx,
                                                           const grpc::ByteBuffer* request,
                                                           grpc::ByteBuffer* response) {
  return Unary(ctx, request, response, &MotionServiceImpl::HandleUpdateControl);
}

grpc::Status MotionServiceImpl::HandleUpdateControl(grpc::CallbackServerContext*,
                                                    const v1::UpdateControlRequest* req,
                                                    v1::UpdateControlResponse* resp) {
  absl::StatusOr<std::shared_ptr<Session>> session = registry_->Get(req->session_id());
  if (!session.ok()) return ToGrpcStatus(session.status());
  if (!req->has_control()) return Invalid("control", "required");
  absl::StatusOr<int64_t> applies =
      (*session)->SetControl(req->control(), "control", MonotonicNowNs(), AtFrame(*req));
  if (!applies.ok()) return ToGrpcStatus(applies.status());
  resp->set_applies_from_frame(*applies);
  return grpc::Status::OK;
}

grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>* MotionServiceImpl::StreamMotion(
    grpc::CallbackServerContext* ctx) {
  return new StreamReactor(this, ctx);
}

grpc::ServerUnaryReactor* MotionServiceImpl::GetStats(grpc::CallbackServerContext* ctx,
                                                      const grpc::ByteBuffer* request,
                                                      grpc::ByteBuffer* response) {
  return Unary(ctx, request, response, &MotionServiceImpl::HandleGetStats);
}

grpc::Status MotionServiceImpl::HandleGetStats(grpc::CallbackServerContext*,
                                               const v1::GetStatsRequest*,
                                               v1::GetStatsResponse* resp) {
  const SessionRegistry::Totals t = registry_->totals();
  resp->set_sessions(t.sessions);
  resp->set_attached_sessions(t.attached);
  resp->set_sessions_created(t.created);
  resp->set_sessions_evicted(t.evicted);
  resp->set_frames_sent(t.frames_sent);
  resp->set_late_frames(t.late_frames);
  for (const auto& s : registry_->Snapshot()) {
    v1::Pacing pacing;
    std::optional<StreamCounters> c = s->stream_counters(&pacing);
    if (!c) continue;
    v1::StreamStats* st = resp->add_streams();
    st->set_session_id(s->id());
    st->set_model(s->model_name());
    st->set_pacing(pacing);
    st->set_frames_sent(c->frames_sent);
    st->set_late_frames(c->late_frames);
    st->set_lag_ms(c->lag_ms);
    st->set_max_lag_ms(c->max_lag_ms);
  }
  resp->set_uptime_seconds((MonotonicNowNs() - start_ns_) / 1e9);
  return grpc::Status::OK;
}

}  // namespace tdbn::server
