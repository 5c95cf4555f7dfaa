// The pacing/batching loop: one thread that steps every session whose next frame is due (REALTIME)
// or whose reader has room (AS_FAST_AS_READ), all due sessions of a model in one model::StepBatch,
// then tells the streams. Also evicts idle sessions. RunOnce is the testable, thread-free core.
#ifndef TDBN_SERVER_PACING_LOOP_H_
#define TDBN_SERVER_PACING_LOOP_H_

#include <cstdint>
#include <functional>
#include <map>
#include <thread>

#include "core/util/mutex.h"
#include "server/session_registry.h"

namespace tdbn::server {

// Monotonic nanoseconds (steady clock) and wall-clock Unix nanoseconds.
int64_t MonotonicNowNs();
int64_t WallNowUnixNs();

class PacingLoop {
 public:
  explicit PacingLoop(SessionRegistry* registry, int max_rounds_per_tick = 64);
  ~PacingLoop();  // Stop()s

  // Steps everything due at `now_ns`; returns when the next frame is due (INT64_MAX if none is
  // time-driven).
  int64_t RunOnce(int64_t now_ns);

  void Start();  // runs RunOnce on a thread, sleeping until the next due time or a Wake()
  void Stop();
  void Wake();  // something changed: a stream attached, a reader made room, a resume

 private:
  void Run();

  SessionRegistry* const registry_;
  const int max_rounds_;
  tdbn::Mutex mu_;
  bool woken_ ABSL_GUARDED_BY(mu_) = false;
  bool stop_ ABSL_GUARDED_BY(mu_) = false;
  tdbn::CondVar wake_;
  std::thread thread_;
  int64_t last_eviction_ns_ = 0;
  // Touched by the loop thread only: reusable buffers per model.
  std::map<const model::Model*, model::BatchStepper> steppers_;
  std::map<const model::Model*, std::vector<model::Frame>> frames_;
};

}  // namespace tdbn::server

#endif  // TDBN_SERVER_PACING_LOOP_H_
