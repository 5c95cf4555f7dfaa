#include "client/multi_stream.h"

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <deque>
#include <memory>
#include <utility>

#include "absl/strings/str_cat.h"
#include "client/frame_copy.h"
#include "client/read_arena.h"
#include "client/steering.h"
#include "core/util/mutex.h"
#include "core/util/tsan_annotations.h"

namespace tdbn {
namespace {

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

}  // namespace

class MultiStream::Call final
    : public grpc::ClientBidiReactor<v1::StreamMotionRequest, v1::StreamMotionResponse> {
 public:
  Call(std::unique_ptr<grpc::ClientContext> context, int num_sessions, MultiStreamOptions options)
      : context_(std::move(context)),
        options_(WithSteeringIds(std::move(options), num_sessions)),
        read_arena_(256 << 10),  // a 100-frame message fits the first block
        read_(read_arena_.Next()),
        counters_(num_sessions),
        origin_ns_(num_sessions, 0) {}

  void Start(v1::MotionService::Stub* stub, const std::vector<std::string>& session_ids) {
    v1::StreamMotionRequest attach;
    v1::AttachMany* many = attach.mutable_attach_many();
    for (size_t i = 0; i < session_ids.size(); ++i) {
      v1::Attach* a = many->add_sessions();
      a->set_session_id(session_ids[i]);
      a->set_pacing(options_.pacing);
      a->set_max_frames_per_chunk(options_.max_frames_per_chunk);
      a->set_steering_id(options_.steering_ids[i]);
      if (i < options_.from_frames.size() && options_.from_frames[i].has_value()) {
        a->set_from_frame(*options_.from_frames[i]);
      }
    }
    stub->async()->StreamMotion(context_.get(), this);
    {
      tdbn::MutexLock lock(&mu_);
      write_ = std::move(attach);
      writing_ = true;
      // The schedule's origin for lateness if the server does not report one: it attaches every
      // session (and starts their schedules) after this, so the figure can only err late.
      sent_ns_ = SteadyNowNs();
    }
    v1::StreamMotionResponse* const read = read_;  // before the hand-off (OnReadDone renews it)
    TDBN_HAPPENS_BEFORE(this);
    StartWrite(&write_);
    StartRead(read);
    StartCall();
  }

  absl::Status Send(uint32_t slot, v1::StreamMotionRequest request) {
    if (slot >= counters_.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("slot ", slot, " out of range (", counters_.size(), " sessions)"));
    }
    request.set_slot(slot);
    {
      tdbn::MutexLock lock(&mu_);
      if (done_ || write_side_closed_) {
        return absl::FailedPreconditionError("the stream has ended");
      }
      if (writing_) {
        queued_.push_back(std::move(request));
        return absl::OkStatus();
      }
      write_ = std::move(request);
      writing_ = true;
      starting_ = true;
    }
    PumpWrites();
    return absl::OkStatus();
  }

  // gRPC hands the reactor from the thread that called Start*/TryCancel to the one that runs the
  // reaction through its own (uninstrumented) queues: each reaction acquires what was released
  // before those calls, and releases on return for OnDone (core/util/tsan_annotations.h).
  void OnWriteDone(bool ok) override {
    TDBN_TSAN_REACTION(this);
    {
      tdbn::MutexLock lock(&mu_);
      writing_ = false;
      // A write can complete inside StartWrite (gRPC runs completions at the end of the call that
      // started them): the starting thread, still in PumpWrites, does the follow-up.
      if (starting_) {
        last_write_ok_ = ok;
        return;
      }
      if (!NextWriteLocked(ok)) return;
    }
    PumpWrites();
  }
  void OnReadDone(bool ok) override {
    TDBN_TSAN_REACTION(this);
    if (!ok) return;  // the server finished: OnDone follows
    size_t delivered = 0;
    std::vector<std::pair<uint32_t, absl::Status>> ended;
    bool finish = false;
    const int64_t now = SteadyNowNs();
    {
      tdbn::MutexLock lock(&mu_);
      switch (read_->kind_case()) {
        case v1::StreamMotionResponse::kAttachedMany:
          attached_ = read_->attached_many();
          for (int i = 0; i < attached_.sessions_size() && i < static_cast<int>(origin_ns_.size());
               ++i) {
            origin_ns_[i] = ScheduleOriginNs(attached_.sessions(i), now, sent_ns_);
          }
          break;
        case v1::StreamMotionResponse::kSessionFrames:
          for (const v1::SlotChunk& chunk : read_->session_frames().chunks()) {
            const uint32_t slot = chunk.slot();
            if (slot >= counters_.size()) continue;
            const bool known = slot < static_cast<uint32_t>(attached_.sessions_size());
            const double fps =
                known && attached_.sessions(slot).fps() > 0 ? attached_.sessions(slot).fps() : 40.0;
            const int64_t first = known ? attached_.sessions(slot).first_frame() : 0;
            StreamCounters& c = counters_[slot];
            for (const v1::Frame& frame : chunk.chunk().frames()) {
              // A session that has its max_frames_per_session waits for the others silently.
              if (options_.max_frames_per_session > 0 &&
                  c.frames >= options_.max_frames_per_session) {
                break;
              }
              const int64_t index = frame.index();
              if (!c.Count(index)) continue;
              if (c.frames == options_.max_frames_per_session) ++sessions_complete_;
              if (delivered == deliver_.size()) deliver_.emplace_back();
              Delivery& d = deliver_[delivered++];
              d.slot = slot;
              d.frame.arrival_ns = now;
              d.frame.lateness_ms = options_.pacing != v1::PACING_AS_FAST_AS_READ
                                        ? LatenessMs(now, origin_ns_[slot], first, index, fps)
                                        : 0;
              OverwriteFrame(frame, &d.frame.frame);
            }
          }
          break;
        case v1::StreamMotionResponse::kSessionEnded: {
          const v1::SessionEnded& e = read_->session_ended();
          ended.push_back(
              {e.slot(), absl::Status(static_cast<absl::StatusCode>(e.code()), e.message())});
          break;
        }
        default:
          break;
      }
      if (options_.max_frames_per_session > 0 && !finishing_ &&
          sessions_complete_ == static_cast<int>(counters_.size())) {
        finishing_ = true;
        finish = true;
      }
    }
    for (size_t i = 0; i < delivered; ++i) options_.on_frame(deliver_[i].slot, deliver_[i].frame);
    if (options_.on_session_ended) {
      for (auto& [slot, status] : ended) options_.on_session_ended(slot, status);
    }
    v1::StreamMotionResponse* const read = read_ = read_arena_.Next();  // before the hand-off
    TDBN_HAPPENS_BEFORE(this);
    if (finish) {
      context_->TryCancel();  // every session has its frames: OnDone reports OK
      return;
    }
    StartRead(read);
  }

  // StartWrite outside mu_ (see OnWriteDone), then whatever a write that completed meanwhile left
  // to do.
  void PumpWrites() {
    for (;;) {
      TDBN_HAPPENS_BEFORE(this);
      StartWrite(&write_);
      tdbn::MutexLock lock(&mu_);
      starting_ = false;
      if (writing_) return;  // OnWriteDone will follow up
      if (!NextWriteLocked(last_write_ok_)) return;
    }
  }

  // After a write completed: the next queued message into write_ (true: the caller starts it).
  bool NextWriteLocked(bool ok) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (!ok) {
      write_side_closed_ = true;  // the call is ending; OnDone follows
      queued_.clear();
      return false;
    }
    if (queued_.empty() || done_) return false;
    if (queued_.size() == 1) {
      write_ = std::move(queued_.front());
      queued_.pop_front();
    } else {
      // What queued while the last write was in flight goes as one steer_many: steering all of a
      // stream's sessions at once costs both sides one message, not one per session.
      write_.Clear();
      auto* requests = write_.mutable_steer_many()->mutable_requests();
      const size_t n = std::min<size_t>(queued_.size(), kMaxSteeringPerMessage);
      requests->Reserve(static_cast<int>(n));
      for (size_t i = 0; i < n; ++i) {
        *requests->Add() = std::move(queued_.front());
        queued_.pop_front();
      }
    }
    writing_ = true;
    starting_ = true;
    return true;
  }

  void OnDone(const grpc::Status& status) override {
    TDBN_HAPPENS_AFTER(this);  // no release on return: Finish() may destroy the call right after
    tdbn::MutexLock lock(&mu_);
    if (finishing_ && status.error_code() == grpc::StatusCode::CANCELLED) {
      status_ = absl::OkStatus();
    } else {
      status_ = absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                             absl::StrCat("StreamMotion(attach_many): ", status.error_message()));
    }
    done_ = true;
    done_cv_.SignalAll();
  }

  absl::Status Finish() {
    bool cancel = false;
    {
      tdbn::MutexLock lock(&mu_);
      if (!done_ && !finishing_) finishing_ = cancel = true;
    }
    TDBN_HAPPENS_BEFORE(this);
    if (cancel) context_->TryCancel();  // unlocked: OnDone may run inside it
    tdbn::MutexLock lock(&mu_);
    while (!done_) done_cv_.Wait(&mu_);
    return status_;
  }

  bool WaitDone(absl::Duration timeout) {
    tdbn::MutexLock lock(&mu_);
    const absl::Time deadline = absl::Now() + timeout;
    while (!done_) {
      const absl::Duration left = deadline - absl::Now();
      if (left <= absl::ZeroDuration()) return false;
      done_cv_.WaitWithTimeout(&mu_, left);
    }
    return true;
  }

  std::vector<StreamCounters> counters() const {
    tdbn::MutexLock lock(&mu_);
    return counters_;
  }
  v1::AttachedMany attached() const {
    tdbn::MutexLock lock(&mu_);
    return attached_;
  }
  int num_sessions() const { return static_cast<int>(counters_.size()); }

  MultiStreamOptions ResumeOptions() const {
    MultiStreamOptions next = options_;
    next.from_frames.assign(counters_.size(), std::nullopt);
    tdbn::MutexLock lock(&mu_);
    for (size_t i = 0; i < counters_.size(); ++i) {
      if (counters_[i].first_frame >= 0) {
        next.from_frames[i] = counters_[i].next_frame;
      } else if (static_cast<int>(i) < attached_.sessions_size()) {
        next.from_frames[i] = attached_.sessions(static_cast<int>(i)).first_frame();
      } else if (i < options_.from_frames.size()) {
        next.from_frames[i] = options_.from_frames[i];
      }
    }
    return next;
  }

 private:
  const std::unique_ptr<grpc::ClientContext> context_;
  const MultiStreamOptions options_;
  mutable tdbn::Mutex mu_;
  tdbn::CondVar done_cv_;
  v1::StreamMotionRequest write_ ABSL_GUARDED_BY(mu_);
  std::deque<v1::StreamMotionRequest> queued_ ABSL_GUARDED_BY(mu_);
  bool writing_ ABSL_GUARDED_BY(mu_) = false;   // a write started and not completed
  bool starting_ ABSL_GUARDED_BY(mu_) = false;  // a thread is in (or about to call) StartWrite
  bool last_write_ok_ ABSL_GUARDED_BY(mu_) = true;
  bool write_side_closed_ ABSL_GUARDED_BY(mu_) = false;
  ReadArena<v1::StreamMotionResponse> read_arena_;  // touched only by the reading side
  v1::StreamMotionResponse* read_;  // one read outstanding; touched only by its callback
  // The frames of one read, handed to on_frame after mu_ is released; the entries (and their
  // frames' sub-messages) are reused read after read (OverwriteFrame).
  struct Delivery {
    uint32_t slot = 0;
    ReceivedFrame frame;
  };
  std::vector<Delivery> deliver_;  // like read_, touched only by OnReadDone
  v1::AttachedMany attached_ ABSL_GUARDED_BY(mu_);
  std::vector<StreamCounters> counters_ ABSL_GUARDED_BY(mu_);
  std::vector<int64_t> origin_ns_ ABSL_GUARDED_BY(mu_);
  int64_t sent_ns_ ABSL_GUARDED_BY(mu_) = 0;
  int sessions_complete_ ABSL_GUARDED_BY(mu_) = 0;
  bool finishing_ ABSL_GUARDED_BY(mu_) = false;
  bool done_ ABSL_GUARDED_BY(mu_) = false;
  absl::Status status_ ABSL_GUARDED_BY(mu_);
};

MultiStream::~MultiStream() {
  call_->Finish().IgnoreError();
  delete call_;
}

absl::Status MultiStream::SetControl(uint32_t slot, const v1::Control& control,
                                     std::optional<int64_t> at_frame) {
  absl::StatusOr<v1::StreamMotionRequest> request = client::SetControlRequest(control, at_frame);
  if (!request.ok()) return request.status();
  return call_->Send(slot, *std::move(request));
}

absl::Status MultiStream::Perturb(uint32_t slot, v1::BodyPart part, int delay_frames,
                                  int duration_frames, std::optional<int64_t> at_frame) {
  absl::StatusOr<v1::StreamMotionRequest> request =
      client::PerturbRequest(part, delay_frames, duration_frames, at_frame);
  if (!request.ok()) return request.status();
  return call_->Send(slot, *std::move(request));
}

absl::Status MultiStream::Pause(uint32_t slot) {
  v1::StreamMotionRequest request;
  request.mutable_pause();
  return call_->Send(slot, std::move(request));
}

absl::Status MultiStream::Resume(uint32_t slot) {
  v1::StreamMotionRequest request;
  request.mutable_resume();
  return call_->Send(slot, std::move(request));
}

absl::Status MultiStream::Finish() { return call_->Finish(); }
bool MultiStream::WaitDone(absl::Duration timeout) { return call_->WaitDone(timeout); }
std::vector<StreamCounters> MultiStream::counters() const { return call_->counters(); }
v1::AttachedMany MultiStream::attached() const { return call_->attached(); }
int MultiStream::num_sessions() const { return call_->num_sessions(); }
MultiStreamOptions MultiStream::ResumeOptions() const { return call_->ResumeOptions(); }

namespace internal {

std::unique_ptr<MultiStream> StartMultiStream(v1::MotionService::Stub* stub,
                                              std::unique_ptr<grpc::ClientContext> context,
                                              const std::vector<std::string>& session_ids,
                                              MultiStreamOptions options) {
  auto* call = new MultiStream::Call(std::move(context), static_cast<int>(session_ids.size()),
                                     std::move(options));
  auto stream = std::make_unique<MultiStream>(call);
  call->Start(stub, session_ids);
  return stream;
}

}  // namespace internal
}  // namespace tdbn
