// One generation session: a model Generator, the control in force, a small window of retained
// frames and (for AS_FAST_AS_READ) generator checkpoints for resumption, and the outbox of the (at
// most one) attached stream. Plain, thread-safe, knows nothing of gRPC; time is passed in
// (monotonic nanoseconds) so tests control it.
#ifndef TDBN_SERVER_SESSION_H_
#define TDBN_SERVER_SESSION_H_

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "core/model/generator.h"
#include "core/util/mutex.h"
#include "server/convert.h"
#include "server/frame_wire.h"
#include "server/session_wakeups.h"
#include "tdbn/v1/motion_service.pb.h"

namespace tdbn::server {

// The attached stream, as the session sees it. Called without the session's lock held.
class StreamSink {
 public:
  virtual ~StreamSink() = default;
  virtual void OnFramesReady() = 0;
  // The session is gone (closed, shut down); the stream should end with `status`.
  virtual void OnSessionEnded(const absl::Status& status) = 0;
};

struct SessionLimits {
  int retained_frames = 256;  // frames kept for a resume, re-sent as they were
  // An AS_FAST_AS_READ stream is written ahead of what its client has read by as much as the
  // HTTP/2 window and the sockets on the way hold: thousands of frames on loopback, ~20,000
  // through a proxy, far more than are retained. While one is attached, the session keeps
  // kResumeCheckpoints copies of its generator spread over the last `resume_window_frames`
  // frames, and a resume from before the retained frames restores the nearest one and generates
  // those frames again, bit for bit (0 = no checkpoints).
  int resume_window_frames = 65536;
  int realtime_outbox = 8;        // frames generated but not yet written, REALTIME
  int max_frames_per_chunk = 64;  // server cap for AS_FAST_AS_READ chunks
};

// Checkpoints per session across the resume window (~4 KB each for the default model), and the
// most changes of control or perturbations recorded to replay from them (older checkpoints go
// first when a client changes the control more often).
inline constexpr int kResumeCheckpoints = 64;
inline constexpr int kMaxRecordedChanges = 4096;
// Changes scheduled ahead (`at_frame`) pending per session: a choreography, not a log.
inline constexpr int kMaxScheduledChanges = 1024;

struct StreamCounters {
  int64_t frames_sent = 0;
  int64_t late_frames = 0;
  double lag_ms = 0;
  double max_lag_ms = 0;
};

// Owned through std::shared_ptr when the pacing loop is to be told of its changes (`wakeups`).
class Session : public std::enable_shared_from_this<Session> {
 public:
  // Validates the request against the model (INVALID_ARGUMENT naming the field). With `wakeups`,
  // the session pushes itself to the list of the loop pacing it (loop 0 until an attach moves it)
  // whenever a frame may have become wanted sooner than that loop scheduled it (attach, resume, a
  // blocked reader made room).
  static absl::StatusOr<std::unique_ptr<Session>> Create(
      std::string id, std::string model_name, std::shared_ptr<const model::Model> model,
      const v1::CreateSessionRequest& request, uint64_t seed, const SessionLimits& limits,
      int64_t now_ns, std::shared_ptr<SessionWakeups> wakeups = nullptr);

  const std::string& id() const { return id_; }
  const std::string& model_name() const { return model_name_; }
  const model::Model& model() const { return *model_; }
  const std::shared_ptr<const model::Model>& shared_model() const { return model_; }

  // Control: each returns the index of the first frame generated with the change in effect.
  // With `at_frame` the change is scheduled: it applies from that frame (a control replaces
  // whatever is then in force). INVALID_ARGUMENT if negative, OUT_OF_RANGE if that frame is made
  // or being made, RESOURCE_EXHAUSTED beyond kMaxScheduledChanges pending; those errors name
  // "at_frame". NOT_FOUND once the session is closed (evicted, CloseSession, shutdown).
  absl::StatusOr<int64_t> SetControl(const v1::Control& control, absl::string_view field,
                                     int64_t now_ns,
                                     std::optional<int64_t> at_frame = std::nullopt);
  absl::StatusOr<int64_t> Perturb(const v1::Perturb& perturb, absl::string_view field,
                                  int64_t now_ns, std::optional<int64_t> at_frame = std::nullopt);
  int64_t Pause(int64_t now_ns);
  int64_t Resume(int64_t now_ns);
  // Exactly-once steering across re-attaches: false if the attached series (its steering_id,
  // nonzero) has already claimed `sequence` or a later one, i.e. the message is a resend to be
  // acknowledged, not applied again. Otherwise records `sequence` and returns true; a sequence of
  // 0, or a series of id 0, is always applied.
  bool ClaimSteering(uint64_t sequence);
  // Undoes the latest claim, of `sequence`, for a request that failed: a resend of it is then
  // applied (or fails again) rather than acknowledged as done.
  void UnclaimSteering(uint64_t sequence);

  // Attaches a stream. FAILED_PRECONDITION if one is attached under another steering series
  // (an attach of the attached stream's own nonzero steering_id replaces it: its client is back on
  // a new connection before this one was noticed dead), OUT_OF_RANGE if `from_frame` is
  // outside [Info().retained_from(), next frame]. Returns the first frame index the stream will
  // get. Frames from before the retained ones are generated again from a checkpoint, as they were
  // (only their server_time_unix_ns differs); a change made meanwhile applies from the first
  // frame never generated before.
  struct AttachOptions {
    std::optional<int64_t> from_frame;
    v1::Pacing pacing = v1::PACING_REALTIME;
    int max_frames_per_chunk = 0;  // 0 = limits.max_frames_per_chunk
    // >= 0: be paced by that loop from now on (the service asks SessionRegistry::ShardFor);
    // -1: stay where it is.
    int shard = -1;
    // Attach.steering_id: the same nonzero id as the previous attach continues its series of
    // steering sequences (ClaimSteering); any other value starts a new one.
    uint64_t steering_id = 0;
  };
  struct Attachment {
    int64_t first_frame = 0;
    int max_frames_per_chunk = 0;
    v1::SessionInfo info;
    int64_t first_frame_due_ns = 0;  // REALTIME: when first_frame is due (monotonic); else 0
    // The stream this attach replaced (same steering series), for the caller to end, unlocked.
    std::shared_ptr<StreamSink> displaced;
  };
  absl::StatusOr<Attachment> Attach(std::shared_ptr<StreamSink> sink, const AttachOptions& options,
                                    int64_t now_ns);
  // Detaches `sink` if it is the attached one; unsent frames stay retained for resumption.
  void Detach(const StreamSink* sink, int64_t now_ns);
  // Ends the session: returns the attached sink (if any) so the caller can tell it, unlocked.
  std::shared_ptr<StreamSink> Close();

  // Up to `max` frames for the attached `sink`, oldest first; counts them as sent.
  std::vector<SharedFrame> TakeFrames(const StreamSink* sink, int max);
  // The same appended to `out`, so the caller can reuse its capacity; returns how many.
  int TakeFrames(const StreamSink* sink, int max, std::vector<SharedFrame>* out);
  // Lock-free hint: false if the outbox was empty when last changed. A frame appended after this
  // returned false is followed by the sink's OnFramesReady, so a false never loses a frame.
  bool HasFramesToTake() const { return outbox_size_.load(std::memory_order_acquire) > 0; }
  // REALTIME: how late the latest frame was generated, milliseconds (lock-free).
  double last_lag_ms() const { return last_lag_ms_.load(std::memory_order_relaxed); }

  // --- Pacing loop side. ---
  // The pacing loop that paces the session (lock-free; changed only by Attach).
  int shard() const { return shard_.load(std::memory_order_acquire); }
  // How many frames may be generated now (0 if detached, paused, closed or the outbox is full),
  // and when the next one is due (INT64_MAX if not time-driven, e.g. waiting for the reader).
  int FramesWanted(int64_t now_ns, int64_t* next_due_ns) const;
  // Claims the session for one step: applies pending perturbations and hands out the generator
  // and the control in force, which stay the stepping thread's until EndStep. The session is not
  // locked meanwhile, so a reader taking frames or a client steering never waits for a batch to
  // be generated; a control change, perturbation or pause made during the step applies from the
  // frame after the one being stepped (and says so). Returns false if no frame is wanted. Every
  // true must be followed by EndStep.
  bool BeginStep(int64_t now_ns, model::Generator** generator, const model::VectorF** control);
  // Appends the stepped frame (retained; in the outbox if a stream is attached); returns the sink
  // to notify (unlocked) or null. `now_ns` is the real time (for lag); the frame may have been
  // generated ahead of it (PacingLoop lookahead).
  std::shared_ptr<StreamSink> EndStep(const model::Frame& frame, int64_t now_ns,
                                      int64_t wall_unix_ns);
  // The pacing loop's schedule. Reschedule: when the next frame is wanted as seen at `now_ns`
  // (`now_ns` if already, INT64_MAX if not time-driven: detached, paused, waiting for the
  // reader); records it as the time the loop will look again. From then until the next
  // Reschedule, an event that makes a frame wanted earlier pushes the session to the wakeups.
  // A loop other than the session's `shard` (it moved meanwhile) changes nothing and gets
  // INT64_MAX: the session's own loop has it.
  int64_t Reschedule(int64_t now_ns, int shard);
  // True if `due_ns` is still the time recorded by the last Reschedule (a heap entry is current).
  bool ScheduledFor(int64_t due_ns) const;

  v1::SessionInfo Info(int64_t now_ns) const;
  bool attached() const;
  bool closed() const;
  // If idle since `since_ns` (detached, or never attached, and untouched since), marks the session
  // closed (an attach fails from then on) and returns true, in one step: a stream that got the
  // session before it was picked cannot attach in between. Close() then frees what it holds.
  bool MarkClosedIfIdleSince(int64_t since_ns);
  std::optional<StreamCounters> stream_counters(v1::Pacing* pacing) const;
  // Frames sent and late frames not yet reported through TakeCounterDeltas (for server totals).
  void TakeCounterDeltas(int64_t* frames_sent, int64_t* late_frames);

 private:
  struct PendingPerturb {
    data::BodyPart part;
    int delay;
    int duration;
  };
  // Resumption beyond the retained frames. A checkpoint is the state before frame `frame` is
  // made; `changes_` records, from the oldest checkpoint on, every control change and
  // perturbation with the frame it was applied to, so that the frames from a checkpoint on can be
  // made again exactly as they were.
  struct Checkpoint {
    int64_t frame;
    model::Generator generator;
    std::shared_ptr<const ResolvedControl> last_control;
    int64_t perturbed_until;
  };
  struct AppliedChange {
    int64_t frame;
    std::shared_ptr<const ResolvedControl> control;  // null: a perturbation
    PendingPerturb perturb;
  };
  // A change asked for a later frame; kept in `scheduled_` by frame, then in the order asked.
  using ScheduledChange = AppliedChange;

  Session(std::string id, std::string model_name, std::shared_ptr<const model::Model> model,
          model::Generator generator, ResolvedControl control, uint64_t seed,
          const SessionLimits& limits, int64_t now_ns, std::shared_ptr<SessionWakeups> wakeups);

  v1::SessionInfo InfoLocked(int64_t now_ns) const ABSL_SHARED_LOCKS_REQUIRED(mu_);
  int FramesWantedLocked(int64_t now_ns, int64_t* next_due_ns) const
      ABSL_SHARED_LOCKS_REQUIRED(mu_);
  int64_t ScheduleNs(int64_t index) const ABSL_SHARED_LOCKS_REQUIRED(mu_);
  int64_t RetainedFromLocked() const ABSL_SHARED_LOCKS_REQUIRED(mu_);
  // The oldest frame a stream can resume from: retained, or regenerated from a checkpoint.
  int64_t ResumableFromLocked() const ABSL_SHARED_LOCKS_REQUIRED(mu_);
  // The first frame that a change made now would reach: the one being stepped is past changing,
  // and frames being generated again (after a rewind) are made as they were the first time.
  int64_t NextUnsteppedLocked() const ABSL_SHARED_LOCKS_REQUIRED(mu_) {
    return std::max(next_frame_ + (stepping_ ? 1 : 0), MadeUntilLocked());
  }
  // The first frame never made: frames below it being made again after a rewind were made before.
  int64_t MadeUntilLocked() const ABSL_SHARED_LOCKS_REQUIRED(mu_) {
    return std::max(next_frame_, replay_until_);
  }
  // BeginStep's part: applies the changes frame next_frame_ is made with (last_control_ is its
  // control) and takes a checkpoint when one is due.
  void ApplyChangesLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void CheckpointIfDueLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void DropOldestCheckpointLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Checks `change.frame` (errors name "at_frame") and queues `change` for it.
  absl::Status ScheduleLocked(ScheduledChange change) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Records a change for replay while there is a checkpoint to replay it from.
  void RecordChangeLocked(AppliedChange change) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void ApplyPerturbLocked(const PendingPerturb& p) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Restores the checkpoint made at frame rewind_to_ (not while stepping).
  void RewindLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Pushes to the wakeups unless already pushed since the last Reschedule.
  void WakeLoopLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const std::string id_;
  const std::string model_name_;
  const std::shared_ptr<const model::Model> model_;
  const uint64_t seed_;
  const SessionLimits limits_;
  const double fps_;
  const std::shared_ptr<SessionWakeups> wakeups_;
  std::atomic<int> shard_{0};  // written under mu_

  mutable tdbn::Mutex mu_;
  // Touched by the stepping thread between BeginStep and EndStep, unlocked; by nobody else.
  model::Generator generator_;
  std::shared_ptr<const ResolvedControl> control_ ABSL_GUARDED_BY(mu_);
  // Between BeginStep and EndStep; the step uses last_control_, which only changes between steps.
  bool stepping_ ABSL_GUARDED_BY(mu_) = false;
  // The steering series of the latest attach, and the highest sequence it has claimed.
  uint64_t steering_id_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t steering_claimed_ ABSL_GUARDED_BY(mu_) = 0;
  uint64_t steering_claimed_before_ ABSL_GUARDED_BY(mu_) = 0;  // before the latest claim
  // A perturbation replaces any replay running (the generator has one), so of those that arrive
  // between two steps only the last matters: keeping one bounds what a paused session holds.
  std::optional<PendingPerturb> pending_perturb_ ABSL_GUARDED_BY(mu_);
  std::deque<ScheduledChange> scheduled_ ABSL_GUARDED_BY(mu_);
  int64_t perturbed_until_ ABSL_GUARDED_BY(mu_) = -1;  // exclusive frame index
  int64_t next_frame_ ABSL_GUARDED_BY(mu_) = 0;
  // The control frame next_frame_ - 1 was made with (the initial one before any frame), and,
  // during a step, the one frame next_frame_ is made with.
  std::shared_ptr<const ResolvedControl> last_control_ ABSL_GUARDED_BY(mu_);

  // Resumption beyond the retained frames (Checkpoint, AppliedChange above).
  std::deque<Checkpoint> checkpoints_ ABSL_GUARDED_BY(mu_);
  std::deque<AppliedChange> changes_ ABSL_GUARDED_BY(mu_);
  // After a rewind, frames below replay_until_ are made again from changes_ (replay_next_ is the
  // next one to apply), and those below deliver_from_ are not sent: the stream resumes there.
  int64_t replay_until_ ABSL_GUARDED_BY(mu_) = 0;
  size_t replay_next_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t deliver_from_ ABSL_GUARDED_BY(mu_) = 0;
  // A rewind decided while a frame was being stepped: the checkpoint's frame, restored when the
  // step ends (-1: none).
  int64_t rewind_to_ ABSL_GUARDED_BY(mu_) = -1;
  bool paused_ ABSL_GUARDED_BY(mu_) = false;
  bool closed_ ABSL_GUARDED_BY(mu_) = false;
  int64_t last_touched_ns_ ABSL_GUARDED_BY(mu_);
  // Contiguous, ends at next_frame_ - 1. Mutable frames only so that the oldest one is reused
  // for the next frame once nobody else holds it: no allocation per frame after warm-up.
  std::deque<std::shared_ptr<EncodedFrame>> retained_ ABSL_GUARDED_BY(mu_);
  v1::Frame scratch_ ABSL_GUARDED_BY(mu_);  // each frame is built here, then serialised

  // The attached stream.
  std::shared_ptr<StreamSink> sink_ ABSL_GUARDED_BY(mu_);
  v1::Pacing pacing_ ABSL_GUARDED_BY(mu_) = v1::PACING_UNSPECIFIED;
  int chunk_ ABSL_GUARDED_BY(mu_) = 1;
  std::deque<SharedFrame> outbox_ ABSL_GUARDED_BY(mu_);
  std::atomic<int> outbox_size_{0};     // outbox_.size(), stored under mu_ after each change
  std::atomic<double> last_lag_ms_{0};  // counters_.lag_ms, likewise
  int64_t schedule_start_ns_ ABSL_GUARDED_BY(mu_) = 0;  // REALTIME: frame schedule_first_ due
  int64_t schedule_first_ ABSL_GUARDED_BY(mu_) = 0;
  StreamCounters counters_ ABSL_GUARDED_BY(mu_);
  int64_t unreported_sent_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t unreported_late_ ABSL_GUARDED_BY(mu_) = 0;

  // Pacing loop bookkeeping (see Reschedule).
  int64_t scheduled_due_ns_ ABSL_GUARDED_BY(mu_);
  bool wake_pushed_ ABSL_GUARDED_BY(mu_) = false;
};

}  // namespace tdbn::server

#endif  // TDBN_SERVER_SESSION_H_
