// A pacing/batching loop: a thread that steps every session of its shard whose next frame is due
// (REALTIME) or whose reader has room (AS_FAST_AS_READ), all due sessions of a model in one
// model::StepBatch, then tells the streams. Loop 0 also evicts idle sessions. RunOnce is the
// testable, thread-free core.
//
// Scheduling: a min-heap of (due time, session) plus the sessions that pushed themselves to the
// registry's SessionWakeups (attach, resume, a blocked reader made room), so a wake touches only
// the sessions that are due, not all of them. With a lookahead L, a wake at `now` also steps the
// sessions due in (now, now + L]: frames are stamped with their scheduled index/time, so such a
// frame is at most L early, never late, and one wake batches many sessions. With a lead D the
// loop wakes D before the earliest due frame and steps what is due by now + D + L: thousands of
// sessions due at one instant take milliseconds to generate and write, and without a lead the
// last of them would be that late. Frames are then D to D + L early (their timestamps are their
// schedule), and "a change applies from the next generated frame" means the first frame due more
// than about D after the change. Both are kept far below a frame period (default 0; the server
// uses D = 5 ms and L = 1 ms of 25 ms).
//
// Shards: a server may run several loops, each pacing its own share of the sessions (its shard
// of the registry, see Session::shard and SessionRegistry::ShardFor), with its own thread(s),
// schedule and wakeups. They never wait for each other: a loop whose thread is blocked in gRPC's
// write path or preempted holds up only its own sessions, where one loop's wake is held up by its
// slowest step or write. A session moves between loops only when a stream attaches.
//
// Threads: with step_threads > 1 a wake's due sessions are cut into chunks that the loop thread
// and its helpers claim as each is free (each chunk is one batch and does its own catch-up
// rounds), then the streams to tell are cut and claimed the same way, so building and writing
// their messages is parallel too. Each session is in one chunk, each stream told once per wake; a
// helper the OS runs late claims less, and the loop never waits for a chunk nobody started.
#ifndef TDBN_SERVER_PACING_LOOP_H_
#define TDBN_SERVER_PACING_LOOP_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>
#include <utility>
#include <vector>

#include "core/util/fork_join.h"
#include "core/util/mutex.h"
#include "server/session_registry.h"

namespace tdbn::server {

// Monotonic nanoseconds (steady clock) and wall-clock Unix nanoseconds.
int64_t MonotonicNowNs();
int64_t WallNowUnixNs();

struct PacingOptions {
  int max_rounds_per_tick = 64;  // frames one session may get per RunOnce (catch-up, chunks)
  int64_t lookahead_ns = 0;      // see the file comment
  int64_t lead_ns = 0;           // see the file comment
  // Every so often the loop looks at every session anyway, so that a missed wakeup (a bug) costs
  // a late frame rather than a stalled stream.
  int64_t rescan_period_ns = 1000000000;
  // Threads that step a wake's sessions, the loop's own included (see the file comment).
  int step_threads = 1;
  // Sessions per chunk (one batched model step) and streams per chunk when telling them.
  int sessions_per_chunk = 32;
  int streams_per_chunk = 4;
  // The registry shard this loop paces, in [0, registry wakeups' shards()).
  int shard = 0;
};

class PacingLoop {
 public:
  explicit PacingLoop(SessionRegistry* registry, PacingOptions options = {});
  ~PacingLoop();  // Stop()s

  // Steps everything due by `now_ns` (+ lookahead); returns when it should run next (`now_ns` if
  // more work is pending right away).
  int64_t RunOnce(int64_t now_ns);

  const PacingOptions& options() const { return options_; }
  // How many per-model batches (a stepper and its buffers) the step threads keep: one per model
  // that a session stepped by this loop still holds. Read between RunOnce calls only.
  size_t model_batches_for_testing() const;

  void Start();  // runs RunOnce on a thread, sleeping until the next due time or a wakeup
  void Stop();
  // Makes the loop look at every session on its next run (and wakes it). Not needed for sessions
  // of the registry: they wake the loop themselves when their pacing changes.
  void Wake();

 private:
  struct Due {
    int64_t due_ns;
    std::weak_ptr<Session> session;
    bool operator>(const Due& other) const { return due_ns > other.due_ns; }
  };
  struct ModelBatch {
    // Weak: a model replaced by a reload goes when its last session does, and its batch with it.
    std::weak_ptr<const model::Model> model;
    std::vector<Session*> sessions;
    model::BatchStepper stepper;
    std::vector<model::Frame> frames;
  };

  // One thread's buffers, reused chunk after chunk: the chunk's sessions, its batches, and the
  // sinks its steps produced during this wake.
  struct ThreadState {
    std::vector<Session*> active;
    std::vector<Session*> next_active;
    std::vector<std::unique_ptr<ModelBatch>> batches;  // one per model alive; few
    std::vector<model::Generator*> generators;
    std::vector<model::VectorF> controls;  // [0, stepping.size()) in use; kept across steps
    std::vector<Session*> stepping;
    std::vector<std::shared_ptr<StreamSink>> to_notify;
    ModelBatch& BatchFor(const std::shared_ptr<const model::Model>& model);
  };

  void Run();
  void Signal();
  // Steps state.active (one chunk) for up to max_rounds_per_tick rounds; collects their sinks.
  void StepChunk(ThreadState& state, int64_t horizon, int64_t now_ns, int64_t wall_unix_ns);

  SessionRegistry* const registry_;
  const PacingOptions options_;
  tdbn::Mutex mu_;
  bool woken_ ABSL_GUARDED_BY(mu_) = false;
  bool stop_ ABSL_GUARDED_BY(mu_) = false;
  tdbn::CondVar wake_;
  std::thread thread_;
  std::atomic<bool> rescan_{true};

  // Touched by RunOnce only (the loop thread): the schedule and reusable buffers.
  int64_t last_eviction_ns_ = 0;
  int64_t last_rescan_ns_ = 0;
  std::vector<Due> heap_;  // min-heap on due_ns
  std::vector<std::weak_ptr<Session>> woken_sessions_;
  std::vector<std::shared_ptr<Session>> candidates_;
  std::vector<ThreadState> threads_;  // one per step thread (ForkJoinPool participant)
  std::vector<std::shared_ptr<StreamSink>> to_notify_;
  tdbn::ForkJoinPool pool_;
};

}  // namespace tdbn::server

#endif  // TDBN_SERVER_PACING_LOOP_H_
