#include "server/pacing_loop.h"

#include <algorithm>
#include <chrono>
#include <functional>
#include <limits>
#include <utility>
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
    : registry_(registry),
      options_(options),
      threads_(std::max(options.step_threads, 1)),
      pool_(std::max(options.step_threads, 1)) {}

PacingLoop::~PacingLoop() { Stop(); }

PacingLoop::ModelBatch& PacingLoop::ThreadState::BatchFor(
    const std::shared_ptr<const model::Model>& model) {
  for (auto& b : batches) {
    // Owner comparison: an address a freed model once had never matches its successor.
    if (!b->model.owner_before(model) && !model.owner_before(b->model)) return *b;
  }
  batches.push_back(std::make_unique<ModelBatch>());
  batches.back()->model = model;
  return *batches.back();
}

size_t PacingLoop::model_batches_for_testing() const {
  size_t n = 0;
  for (const ThreadState& t : threads_) n += t.batches.size();
  return n;
}

namespace {

// [begin, end) of chunk `c` when `n` items are cut into chunks of `per_chunk`.
std::pair<size_t, size_t> ChunkRange(size_t n, int per_chunk, int c) {
  const size_t size = static_cast<size_t>(std::max(per_chunk, 1));
  return {std::min(n, c * size), std::min(n, (c + 1) * size)};
}

int NumChunks(size_t n, int per_chunk) {
  const size_t size = static_cast<size_t>(std::max(per_chunk, 1));
  return static_cast<int>((n + size - 1) / size);
}

}  // namespace

void PacingLoop::StepChunk(ThreadState& state, int64_t horizon, int64_t now_ns,
                           int64_t wall_unix_ns) {
  for (int round = 0; round < options_.max_rounds_per_tick && !state.active.empty(); ++round) {
    // Group the sessions wanting a frame by model: one batch per model.
    std::erase_if(state.batches, [](const auto& b) { return b->model.expired(); });
    for (auto& b : state.batches) b->sessions.clear();
    state.next_active.clear();
    for (Session* s : state.active) state.BatchFor(s->shared_model()).sessions.push_back(s);
    for (auto& batch : state.batches) {
      if (batch->sessions.empty()) continue;
      state.generators.clear();
      state.stepping.clear();
      for (Session* s : batch->sessions) {
        model::Generator* g;
        const model::VectorF* c;
        if (s->BeginStep(horizon, &g, &c)) {
          // Assigned into a kept vector of the same size: no allocation per frame.
          if (state.controls.size() == state.stepping.size()) state.controls.emplace_back();
          state.controls[state.stepping.size()] = *c;
          state.generators.push_back(g);
          state.stepping.push_back(s);
        }
      }
      if (state.stepping.empty()) continue;
      std::vector<model::Frame>& frames = batch->frames;
      if (frames.size() < state.stepping.size()) frames.resize(state.stepping.size());
      absl::Status status = batch->stepper.Step(
          state.generators, absl::MakeConstSpan(state.controls.data(), state.stepping.size()),
          absl::MakeSpan(frames.data(), state.stepping.size()));
      for (size_t i = 0; i < state.stepping.size(); ++i) {
        if (!status.ok()) {
          frames[i].joint_angles_deg.assign(state.stepping[i]->model().layout.num_joint_channels(),
                                            0);
        }
        std::shared_ptr<StreamSink> sink =
            state.stepping[i]->EndStep(frames[i], now_ns, wall_unix_ns);
        if (!status.ok() && sink) {
          sink->OnSessionEnded(absl::InternalError(status.message()));
        }
        if (sink) state.to_notify.push_back(std::move(sink));
        state.next_active.push_back(state.stepping[i]);
      }
    }
    std::swap(state.active, state.next_active);
  }
}

int64_t PacingLoop::RunOnce(int64_t now_ns) {
  const int64_t ttl = registry_->options().idle_ttl_ns;
  const int64_t eviction_period = std::clamp<int64_t>(ttl / 4, 1000000, 1000000000);
  const bool evicts = options_.shard == 0;
  if (evicts && now_ns - last_eviction_ns_ >= eviction_period) {
    registry_->EvictIdle(now_ns);
    last_eviction_ns_ = now_ns;
  }
  const int64_t lead = std::max<int64_t>(options_.lead_ns, 0);
  const int64_t horizon = now_ns + lead + std::max<int64_t>(options_.lookahead_ns, 0);

  // Who might want a frame: every session on a rescan; else the woken ones and the heap's due ones.
  // A session that moved to another loop since it was pushed or scheduled here is that loop's.
  const int shard = options_.shard;
  candidates_.clear();
  if (rescan_.exchange(false) || now_ns - last_rescan_ns_ >= options_.rescan_period_ns) {
    last_rescan_ns_ = now_ns;
    for (auto& s : registry_->Snapshot(shard)) candidates_.push_back(std::move(s));
  }
  registry_->wakeups()->TakeAll(shard, &woken_sessions_);
  for (const auto& w : woken_sessions_) {
    if (auto s = w.lock(); s && s->shard() == shard) candidates_.push_back(std::move(s));
  }
  while (!heap_.empty() && heap_.front().due_ns <= horizon) {
    std::pop_heap(heap_.begin(), heap_.end(), std::greater<>());
    Due due = std::move(heap_.back());
    heap_.pop_back();
    std::shared_ptr<Session> s = due.session.lock();
    // A session rescheduled since (woken, rescanned) has a newer entry; this one is stale.
    if (s && s->shard() == shard && s->ScheduledFor(due.due_ns)) {
      candidates_.push_back(std::move(s));
    }
  }
  // A session must appear once: BeginStep claims it until EndStep (a second claim is refused).
  std::sort(candidates_.begin(), candidates_.end());
  candidates_.erase(std::unique(candidates_.begin(), candidates_.end()), candidates_.end());

  const int64_t wall = WallNowUnixNs();
  // Contiguous runs of the (address-sorted) candidates: each session is stepped by one thread.
  pool_.Run(NumChunks(candidates_.size(), options_.sessions_per_chunk), [&](int c, int p) {
    ThreadState& state = threads_[p];
    state.active.clear();
    const auto [begin, end] = ChunkRange(candidates_.size(), options_.sessions_per_chunk, c);
    for (size_t i = begin; i < end; ++i) state.active.push_back(candidates_[i].get());
    StepChunk(state, horizon, now_ns, wall);
  });

  // The streams are told once all rounds are done: a stream told after every round would write
  // each frame as its own message as soon as it is idle, and AS_FAST_AS_READ would pay gRPC's
  // per-message cost for every frame instead of once per chunk. A stream with sessions in two
  // shards is told once, after both.
  for (ThreadState& state : threads_) {
    for (auto& sink : state.to_notify) to_notify_.push_back(std::move(sink));
    state.to_notify.clear();
  }
  std::sort(to_notify_.begin(), to_notify_.end());
  to_notify_.erase(std::unique(to_notify_.begin(), to_notify_.end()), to_notify_.end());
  pool_.Run(NumChunks(to_notify_.size(), options_.streams_per_chunk), [&](int c, int) {
    const auto [begin, end] = ChunkRange(to_notify_.size(), options_.streams_per_chunk, c);
    for (size_t i = begin; i < end; ++i) to_notify_[i]->OnFramesReady();
  });
  to_notify_.clear();

  int64_t next = evicts ? last_eviction_ns_ + eviction_period : kNever;
  for (const auto& s : candidates_) {
    const int64_t due = s->Reschedule(horizon, shard);
    if (due == kNever) continue;  // parked (an event will wake it), or moved to another loop
    if (due <= horizon) {
      next = now_ns;  // still more to do (rounds exhausted): run again right away
    }
    heap_.push_back({due, s});
    std::push_heap(heap_.begin(), heap_.end(), std::greater<>());
  }
  candidates_.clear();  // drop the references: a closed session must not linger here
  if (!heap_.empty()) next = std::min(next, heap_.front().due_ns - lead);
  if (!registry_->wakeups()->empty(shard)) next = now_ns;
  return std::max(next, now_ns);
}

void PacingLoop::Start() {
  {
    tdbn::MutexLock lock(&mu_);
    stop_ = false;
  }
  registry_->wakeups()->SetListener(options_.shard, [this] { Signal(); });
  thread_ = std::thread([this] { Run(); });
}

void PacingLoop::Stop() {
  {
    tdbn::MutexLock lock(&mu_);
    stop_ = true;
  }
  wake_.SignalAll();
  if (thread_.joinable()) thread_.join();
  registry_->wakeups()->SetListener(options_.shard, nullptr);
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
