#include "server/pacing_loop.h"

#include <algorithm>
#include <chrono>
#include <functional>
#include <limits>
#include <vector>

#include "absl/time/time.h"

namespace tdbn::server {
namespace {

constexpr int64_t kNever = std::numeric_limits<int64_t>::max();

}  // namespace

int64_t MonotonicNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

int64_t WallNowUnixNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

PacingLoop::PacingLoop(SessionRegistry* registry, PacingOptions options)
    : registry_(registry), options_(options) {}

PacingLoop::~PacingLoop() { Stop(); }

PacingLoop::ModelBatch& PacingLoop::BatchFor(const model::Model* model) {
  for (auto& b : batches_) {
    if (b->model == model) return *b;
  }
  batches_.push_back(std::make_unique<ModelBatch>());
  batches_.back()->model = model;
  return *batches_.back();
}

int64_t PacingLoop::RunOnce(int64_t now_ns) {
  const int64_t ttl = registry_->options().idle_ttl_ns;
  const int64_t eviction_period = std::clamp<int64_t>(ttl / 4, 1000000, 1000000000);
  if (now_ns - last_eviction_ns_ >= eviction_period) {
    registry_->EvictIdle(now_ns);
    last_eviction_ns_ = now_ns;
  }
  const int64_t horizon = now_ns + std::max<int64_t>(options_.lookahead_ns, 0);

  // Who might want a frame: every session on a rescan; else the woken ones and the heap's due ones.
  candidates_.clear();
  if (rescan_.exchange(false) || now_ns - last_rescan_ns_ >= options_.rescan_period_ns) {
    last_rescan_ns_ = now_ns;
    for (auto& s : registry_->Snapshot()) candidates_.push_back(std::move(s));
  }
  registry_->wakeups()->TakeAll(&woken_sessions_);
  for (const auto& w : woken_sessions_) {
    if (auto s = w.lock()) candidates_.push_back(std::move(s));
  }
  while (!heap_.empty() && heap_.front().due_ns <= horizon) {
    std::pop_heap(heap_.begin(), heap_.end(), std::greater<>());
    Due due = std::move(heap_.back());
    heap_.pop_back();
    std::shared_ptr<Session> s = due.session.lock();
    // A session rescheduled since (woken, rescanned) has a newer entry; this one is stale.
    if (s && s->ScheduledFor(due.due_ns)) candidates_.push_back(std::move(s));
  }
  // A session must appear once: BeginStep holds its lock until EndStep.
  std::sort(candidates_.begin(), candidates_.end());
  candidates_.erase(std::unique(candidates_.begin(), candidates_.end()), candidates_.end());

  active_.clear();
  for (const auto& s : candidates_) active_.push_back(s.get());
  const int64_t wall = WallNowUnixNs();
  for (int round = 0; round < options_.max_rounds_per_tick && !active_.empty(); ++round) {
    // Group the sessions wanting a frame by model: one batch per model.
    for (auto& b : batches_) b->sessions.clear();
    next_active_.clear();
    for (Session* s : active_) BatchFor(&s->model()).sessions.push_back(s);
    for (auto& batch : batches_) {
      if (batch->sessions.empty()) continue;
      generators_.clear();
      controls_.clear();
      stepping_.clear();
      for (Session* s : batch->sessions) {
        model::Generator* g;
        const model::VectorF* c;
        if (s->BeginStep(horizon, &g, &c)) {
          generators_.push_back(g);
          controls_.push_back(*c);
          stepping_.push_back(s);
        }
      }
      if (stepping_.empty()) continue;
      std::vector<model::Frame>& frames = batch->frames;
      if (frames.size() < stepping_.size()) frames.resize(stepping_.size());
      absl::Status status = batch->stepper.Step(generators_, controls_,
                                                absl::MakeSpan(frames.data(), stepping_.size()));
      for (size_t i = 0; i < stepping_.size(); ++i) {
        if (!status.ok()) {
          frames[i].joint_angles_deg.assign(batch->model->layout.num_joint_channels(), 0);
        }
        std::shared_ptr<StreamSink> sink = stepping_[i]->EndStep(frames[i], now_ns, wall);
        if (!status.ok() && sink) {
          sink->OnSessionEnded(absl::InternalError(status.message()));
        }
        if (sink) to_notify_.push_back(std::move(sink));
        next_active_.push_back(stepping_[i]);
      }
    }
    std::swap(active_, next_active_);
  }
  // The streams are told once all rounds are done: a stream told after every round would write
  // each frame as its own message as soon as it is idle, and AS_FAST_AS_READ would pay gRPC's
  // per-message cost for every frame instead of once per chunk.
  std::sort(to_notify_.begin(), to_notify_.end());
  to_notify_.erase(std::unique(to_notify_.begin(), to_notify_.end()), to_notify_.end());
  for (const auto& sink : to_notify_) sink->OnFramesReady();
  to_notify_.clear();

  int64_t next = last_eviction_ns_ + eviction_period;
  for (const auto& s : candidates_) {
    const int64_t due = s->Reschedule(horizon);
    if (due == kNever) continue;  // parked: an event (attach, resume, room) will wake it
    if (due <= horizon) {
      next = now_ns;  // still more to do (rounds exhausted): run again right away
    }
    heap_.push_back({due, s});
    std::push_heap(heap_.begin(), heap_.end(), std::greater<>());
  }
  candidates_.clear();  // drop the references: a closed session must not linger here
  if (!heap_.empty()) next = std::min(next, heap_.front().due_ns);
  if (!registry_->wakeups()->empty()) next = now_ns;
  return std::max(next, now_ns);
}

void PacingLoop::Start() {
  {
    tdbn::MutexLock lock(&mu_);
    stop_ = false;
  }
  registry_->wakeups()->SetListener([this] { Signal(); });
  thread_ = std::thread([this] { Run(); });
}

void PacingLoop::Stop() {
  {
    tdbn::MutexLock lock(&mu_);
    stop_ = true;
  }
  wake_.SignalAll();
  if (thread_.joinable()) thread_.join();
  registry_->wakeups()->SetListener(nullptr);
}

void PacingLoop::Signal() {
  tdbn::MutexLock lock(&mu_);
  woken_ = true;
  wake_.Signal();
}

void PacingLoop::Wake() {
  rescan_ = true;
  Signal();
}

void PacingLoop::Run() {
  for (;;) {
    const int64_t now = MonotonicNowNs();
    const int64_t next = RunOnce(now);
    tdbn::MutexLock lock(&mu_);
    if (stop_) return;
    if (next > now && !woken_) {
      // Sleep until due, a wakeup or Stop(); in slices of at most 100 ms so that the monotonic
      // clock is re-read often and a missed wake-up costs little.
      const int64_t wait_ns = std::min<int64_t>(next - MonotonicNowNs(), 100000000);
      if (wait_ns > 0) wake_.WaitWithTimeout(&mu_, absl::Nanoseconds(wait_ns));
    }
    woken_ = false;
    if (stop_) return;
  }
}

}  // namespace tdbn::server
