#include "server/session.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/model/perturb_limits.h"

namespace tdbn::server {
namespace {

constexpr int64_t kNever = std::numeric_limits<int64_t>::max();
// Largest init_noise / feedback_noise σ the generator accepts (model::Generator::Create).
constexpr float kMaxNoise = 10;

absl::Status Invalid(absl::string_view field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

}  // namespace

absl::StatusOr<std::unique_ptr<Session>> Session::Create(std::string id, std::string model_name,
                                                         std::shared_ptr<const model::Model> model,
                                                         const v1::CreateSessionRequest& request,
                                                         uint64_t seed, const SessionLimits& limits,
                                                         int64_t now_ns,
                                                         std::shared_ptr<SessionWakeups> wakeups) {
  absl::StatusOr<ResolvedControl> control =
      request.has_initial_control()
          ? ResolveControl(request.initial_control(), *model, "initial_control")
          : DefaultControl(*model);
  if (!control.ok()) return control.status();
  // The generator's own limit on both noises; checked here so that the error names the field
  // (the generator's names neither).
  if (!(request.init_noise() >= 0 && request.init_noise() <= kMaxNoise)) {
    return Invalid("init_noise", "must be in [0, 10]");
  }
  if (request.has_feedback_noise() &&
      !(request.feedback_noise() >= 0 && request.feedback_noise() <= kMaxNoise)) {
    return Invalid("feedback_noise", "must be in [0, 10]");
  }
  // A start needs `order` frames of the clip before it as its past; an earlier one is refused
  // rather than moved, so that a client never gets motion from somewhere it did not ask for.
  const int order = model->crbm.order;
  if (request.start_frame() != 0 && request.start_frame() < order) {
    return Invalid("start_frame",
                   absl::StrCat(request.start_frame(), " is below the model's order ", order,
                                " (must be >= ", order, "; 0 = the order)"));
  }
  if (!request.start_clip().empty()) {
    bool found = false;
    for (const auto& clip : model->seed_clips) {
      found = found || clip.name == request.start_clip() || clip.label == request.start_clip();
    }
    if (!found) {
      return Invalid("start_clip",
                     absl::StrCat("no seed clip or label \"", request.start_clip(), "\""));
    }
  }
  if (request.has_feedback_sampling() &&
      !(request.feedback_sampling() >= 0 && request.feedback_sampling() <= 1)) {
    return Invalid("feedback_sampling", "must be in [0, 1]");
  }
  if (request.has_transition_halflife_s() &&
      !(request.transition_halflife_s() >= 0 && request.transition_halflife_s() <= 10)) {
    return Invalid("transition_halflife_s", "must be in [0, 10] seconds");
  }
  model::GeneratorOptions options = model::ModelGeneratorOptions(*model);
  options.seed = seed;
  options.fill_channels = false;  // frames go out as joint angles + root (convert.h)
  options.start_clip = request.start_clip();
  options.start_frame = request.start_frame() == 0 ? order : request.start_frame();
  options.init_noise = request.init_noise();
  if (request.has_feedback_noise()) options.feedback_noise = request.feedback_noise();
  if (request.has_feedback_sampling()) options.feedback_sampling = request.feedback_sampling();
  if (request.has_transition_halflife_s()) {
    options.transition_halflife_s = request.transition_halflife_s();
  }
  absl::StatusOr<model::Generator> generator = model::Generator::Create(model, options);
  if (!generator.ok()) {
    return Invalid("start_clip/start_frame", generator.status().message());
  }
  return std::unique_ptr<Session>(
      new Session(std::move(id), std::move(model_name), std::move(model), *std::move(generator),
                  *std::move(control), seed, limits, now_ns, std::move(wakeups)));
}

Session::Session(std::string id, std::string model_name, std::shared_ptr<const model::Model> model,
                 model::Generator generator, ResolvedControl control, uint64_t seed,
                 const SessionLimits& limits, int64_t now_ns,
                 std::shared_ptr<SessionWakeups> wakeups)
    : id_(std::move(id)),
      model_name_(std::move(model_name)),
      model_(std::move(model)),
      seed_(seed),
      limits_(limits),
      fps_(model_->fps > 0 ? model_->fps : 40.0),
      wakeups_(std::move(wakeups)),
      generator_(std::move(generator)),
      control_(std::make_shared<const ResolvedControl>(std::move(control))),
      last_control_(control_),
      last_touched_ns_(now_ns),
      scheduled_due_ns_(kNever) {}

void Session::WakeLoopLocked() {
  if (wakeups_ == nullptr || wake_pushed_) return;
  wake_pushed_ = true;
  wakeups_->Push(shard_.load(std::memory_order_relaxed), weak_from_this());
}

absl::StatusOr<int64_t> Session::SetControl(const v1::Control& control, absl::string_view field,
                                            int64_t now_ns, std::optional<int64_t> at_frame) {
  absl::StatusOr<ResolvedControl> resolved = ResolveControl(control, *model_, field);
  if (!resolved.ok()) return resolved.status();
  auto shared = std::make_shared<const ResolvedControl>(*std::move(resolved));
  tdbn::MutexLock lock(&mu_);
  // A caller holding the session from a registry lookup races its eviction or CloseSession; a
  // change acknowledged for a session that is gone would be a lie.
  if (closed_) return absl::NotFoundError(absl::StrCat("session ", id_, " is closed"));
  last_touched_ns_ = std::max(last_touched_ns_, now_ns);
  if (at_frame.has_value()) {
    if (absl::Status s = ScheduleLocked({*at_frame, std::move(shared), {}}); !s.ok()) {
      return s;
    }
    return *at_frame;
  }
  control_ = std::move(shared);
  return NextUnsteppedLocked();
}

absl::StatusOr<int64_t> Session::Perturb(const v1::Perturb& perturb, absl::string_view field,
                                         int64_t now_ns, std::optional<int64_t> at_frame) {
  absl::StatusOr<data::BodyPart> part = ToBodyPart(perturb.part(), absl::StrCat(field, ".part"));
  if (!part.ok()) return part.status();
  if (perturb.delay_frames() < model::kMinPerturbDelayFrames ||
      perturb.delay_frames() > model::kMaxPerturbDelayFrames) {
    return Invalid(absl::StrCat(field, ".delay_frames"),
                   absl::StrCat("must be in [", model::kMinPerturbDelayFrames, ", ",
                                model::kMaxPerturbDelayFrames, "]"));
  }
  if (perturb.duration_frames() < model::kMinPerturbDurationFrames ||
      perturb.duration_frames() > model::kMaxPerturbDurationFrames) {
    return Invalid(absl::StrCat(field, ".duration_frames"),
                   absl::StrCat("must be in [", model::kMinPerturbDurationFrames, ", ",
                                model::kMaxPerturbDurationFrames, "]"));
  }
  const PendingPerturb pending{*part, perturb.delay_frames(), perturb.duration_frames()};
  tdbn::MutexLock lock(&mu_);
  if (closed_) return absl::NotFoundError(absl::StrCat("session ", id_, " is closed"));
  // Refused now rather than acknowledged and dropped when applied: whether the seed clip can
  // replay it does not depend on the session's state.
  if (absl::Status s = generator_.CheckPerturb(pending.delay, pending.duration); !s.ok()) {
    return Invalid(absl::StrCat(field, ".duration_frames"), s.message());
  }
  last_touched_ns_ = std::max(last_touched_ns_, now_ns);
  if (at_frame.has_value()) {
    if (absl::Status s = ScheduleLocked({*at_frame, nullptr, pending}); !s.ok()) return s;
    return *at_frame;
  }
  pending_perturb_ = pending;
  return NextUnsteppedLocked();
}

absl::Status Session::ScheduleLocked(ScheduledChange change) {
  if (change.frame < 0) {
    return Invalid("at_frame", absl::StrCat("must be >= 0, got ", change.frame));
  }
  const int64_t reachable = NextUnsteppedLocked();
  if (change.frame < reachable) {
    return absl::OutOfRangeError(
        absl::StrCat("at_frame: frame ", change.frame,
                     " is already generated; the first frame a change can reach is ", reachable));
  }
  if (scheduled_.size() >= static_cast<size_t>(kMaxScheduledChanges)) {
    return absl::ResourceExhaustedError(absl::StrCat(
        "at_frame: ", kMaxScheduledChanges, " changes are already scheduled on this session"));
  }
  auto after = std::upper_bound(
      scheduled_.begin(), scheduled_.end(), change.frame,
      [](int64_t frame, const ScheduledChange& queued) { return frame < queued.frame; });
  scheduled_.insert(after, std::move(change));
  return absl::OkStatus();
}

bool Session::ClaimSteering(uint64_t sequence) {
  tdbn::MutexLock lock(&mu_);
  if (sequence == 0 || steering_id_ == 0) return true;
  if (sequence <= steering_claimed_) return false;
  steering_claimed_before_ = std::exchange(steering_claimed_, sequence);
  return true;
}

void Session::UnclaimSteering(uint64_t sequence) {
  tdbn::MutexLock lock(&mu_);
  if (sequence != 0 && steering_claimed_ == sequence) steering_claimed_ = steering_claimed_before_;
}

int64_t Session::Pause(int64_t now_ns) {
  tdbn::MutexLock lock(&mu_);
  paused_ = true;
  last_touched_ns_ = std::max(last_touched_ns_, now_ns);
  return NextUnsteppedLocked();
}

int64_t Session::Resume(int64_t now_ns) {
  tdbn::MutexLock lock(&mu_);
  // The schedule's anchor, even mid-step: clients time the frames from it (Ack.applies_from_frame).
  // It is the first frame the stream gets: frames being made again after a rewind (below
  // deliver_from_) are not sent, so they are not paced either, as at an attach.
  const int64_t anchor = std::max(next_frame_, deliver_from_);
  if (paused_) {
    paused_ = false;
    schedule_start_ns_ = now_ns;  // the realtime schedule restarts: no burst of "missed" frames
    schedule_first_ = anchor;
    WakeLoopLocked();
  }
  last_touched_ns_ = std::max(last_touched_ns_, now_ns);
  return anchor;
}

int64_t Session::RetainedFromLocked() const {
  return retained_.empty() ? next_frame_ : retained_.front()->index;
}

int64_t Session::ResumableFromLocked() const {
  const int64_t retained_from = RetainedFromLocked();
  return checkpoints_.empty() ? retained_from : std::min(checkpoints_.front().frame, retained_from);
}

absl::StatusOr<Session::Attachment> Session::Attach(std::shared_ptr<StreamSink> sink,
                                                    const AttachOptions& options, int64_t now_ns) {
  tdbn::MutexLock lock(&mu_);
  if (closed_) return absl::NotFoundError(absl::StrCat("session ", id_, " is closed"));
  const bool replacing = sink_ != nullptr;
  if (replacing && (options.steering_id == 0 || options.steering_id != steering_id_)) {
    return absl::FailedPreconditionError(absl::StrCat(
        "session ", id_,
        " already has a stream attached (only its own client, re-attaching with the same "
        "attach.steering_id, can replace it)"));
  }
  const int64_t retained_from = RetainedFromLocked();
  // While frames are being made again, those up to replay_until_ have been made before.
  const int64_t made_until = MadeUntilLocked();
  const int64_t first = options.from_frame.value_or(made_until);
  const int64_t resumable_from = ResumableFromLocked();
  if (first < resumable_from || first > made_until) {
    return absl::OutOfRangeError(absl::StrCat("attach.from_frame ", first,
                                              " is outside the resumable window [", resumable_from,
                                              ", ", made_until, "]"));
  }
  if (options.max_frames_per_chunk < 0) {
    return Invalid("attach.max_frames_per_chunk", "must be >= 0");
  }
  // A rewind decided by an attach that has gone again before it took effect is decided anew.
  rewind_to_ = -1;
  const bool rewinding = first < retained_from;
  if (rewinding) {
    // The latest checkpoint at or before `first`: the frames from it to `first` are made again
    // without being sent.
    auto cp = std::upper_bound(checkpoints_.begin(), checkpoints_.end(), first,
                               [](int64_t f, const Checkpoint& c) { return f < c.frame; });
    rewind_to_ = std::prev(cp)->frame;
    if (!stepping_) RewindLocked();
  }
  deliver_from_ = first;
  std::shared_ptr<StreamSink> displaced = replacing ? std::move(sink_) : nullptr;
  if (options.steering_id != steering_id_) {  // a series of id 0 claims nothing
    steering_id_ = options.steering_id;
    steering_claimed_ = 0;
    steering_claimed_before_ = 0;
  }
  sink_ = std::move(sink);
  pacing_ = options.pacing == v1::PACING_UNSPECIFIED ? v1::PACING_REALTIME : options.pacing;
  chunk_ = options.max_frames_per_chunk == 0
               ? limits_.max_frames_per_chunk
               : std::min(options.max_frames_per_chunk, limits_.max_frames_per_chunk);
  chunk_ = std::max(chunk_, 1);
  outbox_.clear();
  if (!rewinding) {
    for (const auto& f : retained_) {
      if (f->index >= first) outbox_.push_back(f);
    }
  }
  outbox_size_.store(static_cast<int>(outbox_.size()), std::memory_order_release);
  schedule_start_ns_ = now_ns;
  // REALTIME: retained frames go out at once, and the schedule goes on from the next frame; frames
  // made again are paced from the first one the stream gets.
  schedule_first_ = rewinding ? first : std::max(first, next_frame_);
  counters_ = StreamCounters{};
  last_lag_ms_.store(0, std::memory_order_relaxed);
  last_touched_ns_ = std::max(last_touched_ns_, now_ns);
  if (wakeups_ != nullptr && options.shard >= 0 && options.shard < wakeups_->shards() &&
      options.shard != shard_.load(std::memory_order_relaxed)) {
    // The old loop's schedule entries go stale (ScheduledFor) and it drops the session when it
    // next sees it; the new loop learns of it from the push below.
    shard_.store(options.shard, std::memory_order_release);
    scheduled_due_ns_ = kNever;
    wake_pushed_ = false;
  }
  WakeLoopLocked();
  Attachment a;
  a.first_frame = first;
  a.max_frames_per_chunk = chunk_;
  a.info = InfoLocked(now_ns);
  if (pacing_ == v1::PACING_REALTIME) a.first_frame_due_ns = ScheduleNs(first);
  a.displaced = std::move(displaced);
  return a;
}

void Session::Detach(const StreamSink* sink, int64_t now_ns) {
  tdbn::MutexLock lock(&mu_);
  if (sink_.get() != sink || sink == nullptr) return;
  sink_.reset();
  outbox_.clear();
  outbox_size_.store(0, std::memory_order_release);
  pacing_ = v1::PACING_UNSPECIFIED;
  last_touched_ns_ = std::max(last_touched_ns_, now_ns);
}

std::shared_ptr<StreamSink> Session::Close() {
  tdbn::MutexLock lock(&mu_);
  closed_ = true;
  checkpoints_.clear();
  changes_.clear();
  outbox_.clear();
  outbox_size_.store(0, std::memory_order_release);
  return std::exchange(sink_, nullptr);
}

std::vector<SharedFrame> Session::TakeFrames(const StreamSink* sink, int max) {
  std::vector<SharedFrame> out;
  TakeFrames(sink, max, &out);
  return out;
}

int Session::TakeFrames(const StreamSink* sink, int max, std::vector<SharedFrame>* out) {
  tdbn::MutexLock lock(&mu_);
  if (sink_.get() != sink || sink == nullptr) return 0;
  const int n = std::min<int>(max, static_cast<int>(outbox_.size()));
  out->reserve(out->size() + n);
  for (int i = 0; i < n; ++i) {
    out->push_back(std::move(outbox_.front()));
    outbox_.pop_front();
  }
  outbox_size_.store(static_cast<int>(outbox_.size()), std::memory_order_release);
  counters_.frames_sent += n;
  unreported_sent_ += n;
  // Parked (the outbox was full, or AS_FAST_AS_READ had its chunks buffered): there may be room.
  if (n > 0 && scheduled_due_ns_ == kNever) WakeLoopLocked();
  return n;
}

int64_t Session::ScheduleNs(int64_t index) const {
  return schedule_start_ns_ +
         static_cast<int64_t>(std::llround((index - schedule_first_) * 1e9 / fps_));
}

int Session::FramesWantedLocked(int64_t now_ns, int64_t* next_due_ns) const {
  *next_due_ns = kNever;
  if (sink_ == nullptr || paused_ || closed_) return 0;
  if (pacing_ == v1::PACING_AS_FAST_AS_READ) {
    const int room = 2 * chunk_ - static_cast<int>(outbox_.size());
    return std::max(room, 0);
  }
  const int room = limits_.realtime_outbox - static_cast<int>(outbox_.size());
  if (room <= 0) return 0;  // the reader is behind: wait for it, the schedule stays anchored
  const int64_t due_at = ScheduleNs(next_frame_);
  if (due_at > now_ns) {
    *next_due_ns = due_at;
    return 0;
  }
  // Frames whose schedule has passed: n with start + (n - first)/fps <= now.
  const int64_t last_due =
      schedule_first_ +
      static_cast<int64_t>(std::floor((now_ns - schedule_start_ns_) * fps_ / 1e9));
  const int64_t due = std::max<int64_t>(last_due - next_frame_ + 1, 1);
  return static_cast<int>(std::min<int64_t>(due, room));
}

int Session::FramesWanted(int64_t now_ns, int64_t* next_due_ns) const {
  tdbn::MutexLock lock(&mu_);
  return FramesWantedLocked(now_ns, next_due_ns);
}

bool Session::BeginStep(int64_t now_ns, model::Generator** generator,
                        const model::VectorF** control) {
  tdbn::MutexLock lock(&mu_);
  int64_t next_due;
  if (stepping_ || FramesWantedLocked(now_ns, &next_due) <= 0) return false;
  stepping_ = true;
  ApplyChangesLocked();
  *generator = &generator_;
  *control = &last_control_->pattern;  // stays: last_control_ changes only between steps
  return true;
}

void Session::ApplyPerturbLocked(const PendingPerturb& p) {
  // Checked on arrival (Generator::CheckPerturb); should it fail anyway, the request was
  // acknowledged already, so the perturbation is dropped rather than the stream broken. It
  // replaces a replay still running, and so does the flag's end.
  if (generator_.Perturb(p.part, p.delay, p.duration).ok()) {
    perturbed_until_ = next_frame_ + p.duration;
  }
}

void Session::ApplyChangesLocked() {
  if (next_frame_ < replay_until_) {
    // Made again: the changes this frame was made with the first time, in their order.
    while (replay_next_ < changes_.size() && changes_[replay_next_].frame == next_frame_) {
      const AppliedChange& change = changes_[replay_next_++];
      if (change.control != nullptr) {
        last_control_ = change.control;
      } else {
        ApplyPerturbLocked(change.perturb);
      }
    }
    return;
  }
  CheckpointIfDueLocked();  // the state before this frame's changes
  // Scheduled frames are never below MadeUntilLocked(), so none is due while replaying.
  while (!scheduled_.empty() && scheduled_.front().frame <= next_frame_) {
    ScheduledChange& due = scheduled_.front();
    if (due.control != nullptr) {
      control_ = std::move(due.control);
    } else {
      pending_perturb_ = due.perturb;
    }
    scheduled_.pop_front();
  }
  if (pending_perturb_.has_value()) {
    ApplyPerturbLocked(*pending_perturb_);
    RecordChangeLocked({next_frame_, nullptr, *pending_perturb_});
    pending_perturb_.reset();
  }
  if (control_ != last_control_) {
    last_control_ = control_;
    RecordChangeLocked({next_frame_, control_, {}});
  }
}

void Session::CheckpointIfDueLocked() {
  // The window reaches back resume_window_frames whatever the pacing, so that a REALTIME stream
  // after an AS_FAST_AS_READ one lets the checkpoints and changes go.
  const int64_t window = limits_.resume_window_frames;
  while (!checkpoints_.empty() && checkpoints_.front().frame < next_frame_ - window) {
    DropOldestCheckpointLocked();
  }
  if (pacing_ != v1::PACING_AS_FAST_AS_READ || window <= 0) return;
  const int64_t interval =
      std::max<int64_t>(1, (window + kResumeCheckpoints - 1) / kResumeCheckpoints);
  if (checkpoints_.empty() || next_frame_ >= checkpoints_.back().frame + interval) {
    checkpoints_.push_back({next_frame_, generator_.Snapshot(), last_control_, perturbed_until_});
  }
}

void Session::RecordChangeLocked(AppliedChange change) {
  if (checkpoints_.empty()) return;  // nothing to replay from
  changes_.push_back(std::move(change));
  while (static_cast<int>(changes_.size()) > kMaxRecordedChanges && !checkpoints_.empty()) {
    DropOldestCheckpointLocked();
  }
}

void Session::DropOldestCheckpointLocked() {
  checkpoints_.pop_front();
  while (!changes_.empty() &&
         (checkpoints_.empty() || changes_.front().frame < checkpoints_.front().frame)) {
    changes_.pop_front();
  }
}

void Session::RewindLocked() {
  auto cp = std::find_if(checkpoints_.begin(), checkpoints_.end(),
                         [this](const Checkpoint& c) { return c.frame == rewind_to_; });
  rewind_to_ = -1;
  if (cp == checkpoints_.end()) return;  // closed meanwhile: checkpoints go only with the session
  replay_until_ = std::max(replay_until_, next_frame_);
  generator_ = cp->generator;
  next_frame_ = cp->frame;
  last_control_ = cp->last_control;
  perturbed_until_ = cp->perturbed_until;
  replay_next_ = std::lower_bound(changes_.begin(), changes_.end(), cp->frame,
                                  [](const AppliedChange& c, int64_t f) { return c.frame < f; }) -
                 changes_.begin();
  // Retained frames stay contiguous up to next_frame_ - 1; the later ones are made again.
  while (!retained_.empty() && retained_.back()->index >= next_frame_) retained_.pop_back();
}

std::shared_ptr<StreamSink> Session::EndStep(const model::Frame& frame, int64_t now_ns,
                                             int64_t wall_unix_ns) {
  tdbn::MutexLock lock(&mu_);
  stepping_ = false;
  std::shared_ptr<EncodedFrame> encoded;
  if (static_cast<int>(retained_.size()) >= limits_.retained_frames &&
      retained_.front().use_count() == 1) {
    // Nobody else holds the oldest frame (only the retention and outbox hand out references, and
    // both under mu_): it is reused, and its bytes' capacity with it, rather than freed and a new
    // one allocated.
    encoded = std::move(retained_.front());
    retained_.pop_front();
  } else {
    encoded = std::make_shared<EncodedFrame>();
  }
  ToProtoFrame(frame, *last_control_, fps_, model_->layout.root_motion, wall_unix_ns, &scratch_);
  scratch_.set_index(next_frame_);
  scratch_.set_timestamp_ns(static_cast<int64_t>(std::llround(next_frame_ * 1e9 / fps_)));
  scratch_.set_perturbed(next_frame_ < perturbed_until_);
  encoded->index = next_frame_;
  // A string grown in place doubles its capacity, and over a session's life every retained frame
  // would end up with about twice the room it needs: a frame that outgrows its string gets a new
  // one sized for it, with a little slack as frames grow by a few bytes over a session.
  const size_t size = scratch_.ByteSizeLong();  // also caches the sizes for the write below
  if (encoded->wire.capacity() < size) {
    std::string fresh;
    fresh.reserve(size + 32);
    encoded->wire.swap(fresh);
  }
  encoded->wire.resize(size);  // within the capacity: no allocation
  scratch_.SerializeWithCachedSizesToArray(reinterpret_cast<uint8_t*>(encoded->wire.data()));
  // A frame made again was due long ago: it says nothing about how late the loop is.
  const bool made_again = next_frame_ < replay_until_;
  if (pacing_ == v1::PACING_REALTIME && !made_again) {
    const double lag_ms = std::max<double>(0, (now_ns - ScheduleNs(next_frame_)) / 1e6);
    counters_.lag_ms = lag_ms;
    last_lag_ms_.store(lag_ms, std::memory_order_relaxed);
    counters_.max_lag_ms = std::max(counters_.max_lag_ms, lag_ms);
    if (lag_ms > 1e3 / fps_) {
      ++counters_.late_frames;
      ++unreported_late_;
    }
  }
  // The stream may have detached (or the session closed) during the step: the frame is still
  // retained for a resume, but there is nobody to send it to now. After an attach that rewinds,
  // frames before the one it resumes from are made but not sent.
  const bool send = sink_ != nullptr && rewind_to_ < 0 && next_frame_ >= deliver_from_;
  if (send) {
    outbox_.push_back(encoded);
    outbox_size_.store(static_cast<int>(outbox_.size()), std::memory_order_release);
  }
  retained_.push_back(std::move(encoded));
  while (static_cast<int>(retained_.size()) > limits_.retained_frames) retained_.pop_front();
  ++next_frame_;
  if (rewind_to_ >= 0) RewindLocked();  // decided during this step
  return send ? sink_ : nullptr;
}

int64_t Session::Reschedule(int64_t now_ns, int shard) {
  tdbn::MutexLock lock(&mu_);
  if (shard != shard_.load(std::memory_order_relaxed)) return kNever;
  wake_pushed_ = false;
  int64_t next_due;
  scheduled_due_ns_ = FramesWantedLocked(now_ns, &next_due) > 0 ? now_ns : next_due;
  return scheduled_due_ns_;
}

bool Session::ScheduledFor(int64_t due_ns) const {
  tdbn::MutexLock lock(&mu_);
  return scheduled_due_ns_ == due_ns;
}

v1::SessionInfo Session::InfoLocked(int64_t now_ns) const {
  v1::SessionInfo info;
  info.set_session_id(id_);
  info.set_model(model_name_);
  info.set_next_frame(MadeUntilLocked());
  *info.mutable_control() = control_->proto;
  info.set_attached(sink_ != nullptr);
  info.set_paused(paused_);
  info.set_seed(seed_);
  info.set_pacing(pacing_);
  info.set_retained_from(ResumableFromLocked());
  info.set_scheduled_changes(static_cast<int32_t>(scheduled_.size()));
  info.set_idle_seconds(sink_ != nullptr ? 0
                                         : std::max<int64_t>(0, now_ns - last_touched_ns_) / 1e9);
  return info;
}

v1::SessionInfo Session::Info(int64_t now_ns) const {
  tdbn::MutexLock lock(&mu_);
  return InfoLocked(now_ns);
}

bool Session::attached() const {
  tdbn::MutexLock lock(&mu_);
  return sink_ != nullptr;
}

bool Session::closed() const {
  tdbn::MutexLock lock(&mu_);
  return closed_;
}

bool Session::MarkClosedIfIdleSince(int64_t since_ns) {
  tdbn::MutexLock lock(&mu_);
  if (closed_ || sink_ != nullptr || last_touched_ns_ > since_ns) return false;
  closed_ = true;
  return true;
}

std::optional<StreamCounters> Session::stream_counters(v1::Pacing* pacing) const {
  tdbn::MutexLock lock(&mu_);
  if (sink_ == nullptr) return std::nullopt;
  *pacing = pacing_;
  return counters_;
}

void Session::TakeCounterDeltas(int64_t* frames_sent, int64_t* late_frames) {
  tdbn::MutexLock lock(&mu_);
  *frames_sent += std::exchange(unreported_sent_, 0);
  *late_frames += std::exchange(unreported_late_, 0);
}

}  // namespace tdbn::server
