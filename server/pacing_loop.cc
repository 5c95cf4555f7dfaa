#include "server/pacing_loop.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <map>
#include <vector>

#include "absl/time/time.h"

namespace tdbn::server {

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

PacingLoop::PacingLoop(SessionRegistry* registry, int max_rounds_per_tick)
    : registry_(registry), max_rounds_(max_rounds_per_tick) {}

PacingLoop::~PacingLoop() { Stop(); }

int64_t PacingLoop::RunOnce(int64_t now_ns) {
  const int64_t ttl = registry_->options().idle_ttl_ns;
  const int64_t eviction_period = std::clamp<int64_t>(ttl / 4, 1000000, 1000000000);
  if (now_ns - last_eviction_ns_ >= eviction_period) {
    registry_->EvictIdle(now_ns);
    last_eviction_ns_ = now_ns;
  }

  std::vector<std::shared_ptr<Session>> sessions = registry_->Snapshot();
  // Sessions are locked in address order so that the loop's multi-lock is consistent.
  std::sort(sessions.begin(), sessions.end());
  std::vector<std::shared_ptr<StreamSink>> to_notify;
  std::vector<model::Generator*> generators;
  std::vector<model::VectorF> controls;
  std::vector<Session*> stepping;
  const int64_t wall = WallNowUnixNs();
  for (int round = 0; round < max_rounds_; ++round) {
    // Group the sessions wanting a frame by model: one batch per model.
    std::map<const model::Model*, std::vector<Session*>> by_model;
    for (const auto& s : sessions) {
      int64_t next_due;
      if (s->FramesWanted(now_ns, &next_due) > 0) by_model[&s->model()].push_back(s.get());
    }
    if (by_model.empty()) break;
    for (auto& [model, group] : by_model) {
      generators.clear();
      controls.clear();
      stepping.clear();
      for (Session* s : group) {
        model::Generator* g;
        const model::VectorF* c;
        if (s->BeginStep(now_ns, &g, &c)) {
          generators.push_back(g);
          controls.push_back(*c);
          stepping.push_back(s);
        }
      }
      if (stepping.empty()) continue;
      std::vector<model::Frame>& frames = frames_[model];
      if (frames.size() < stepping.size()) frames.resize(stepping.size());
      absl::Status status = steppers_[model].Step(generators, controls,
                                                  absl::MakeSpan(frames.data(), stepping.size()));
      for (size_t i = 0; i < stepping.size(); ++i) {
        if (!status.ok()) frames[i].joint_angles_deg.assign(model->layout.num_joint_channels(), 0);
        std::shared_ptr<StreamSink> sink = stepping[i]->EndStep(frames[i], now_ns, wall);
        if (!status.ok() && sink) {
          sink->OnSessionEnded(absl::InternalError(status.message()));
        }
        if (sink && std::find(to_notify.begin(), to_notify.end(), sink) == to_notify.end()) {
          to_notify.push_back(std::move(sink));
        }
      }
    }
    // Tell the streams after each round so that writing overlaps the next round's stepping.
    for (const auto& sink : to_notify) sink->OnFramesReady();
    to_notify.clear();
  }
  int64_t next = std::numeric_limits<int64_t>::max();
  for (const auto& s : sessions) {
    int64_t due;
    if (s->FramesWanted(now_ns, &due) > 0) return now_ns;  // still more: run again right away
    next = std::min(next, due);
  }
  return std::min(next, last_eviction_ns_ + eviction_period);
}

void PacingLoop::Start() {
  {
    tdbn::MutexLock lock(&mu_);
    stop_ = false;
  }
  thread_ = std::thread([this] { Run(); });
}

void PacingLoop::Stop() {
  {
    tdbn::MutexLock lock(&mu_);
    stop_ = true;
  }
  wake_.SignalAll();
  if (thread_.joinable()) thread_.join();
}

void PacingLoop::Wake() {
  tdbn::MutexLock lock(&mu_);
  woken_ = true;
  wake_.Signal();
}

void PacingLoop::Run() {
  for (;;) {
    const int64_t now = MonotonicNowNs();
    const int64_t next = RunOnce(now);
    tdbn::MutexLock lock(&mu_);
    if (stop_) return;
    if (next > now) {
      // Sleep until due, a Wake() or Stop(); in slices of at most 100 ms so that the monotonic
      // clock is re-read often and a missed wake-up costs little.
      const int64_t wait_ns = std::min<int64_t>(next - now, 100000000);
      if (!woken_ && !stop_) wake_.WaitWithTimeout(&mu_, absl::Nanoseconds(wait_ns));
    }
    woken_ = false;
    if (stop_) return;
  }
}

}  // namespace tdbn::server
