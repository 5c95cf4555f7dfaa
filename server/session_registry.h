// The open sessions of a server: creation under a limit, lookup, close, idle eviction, and the
// server-wide counters. Plain and thread-safe; time is passed in.
#ifndef TDBN_SERVER_SESSION_REGISTRY_H_
#define TDBN_SERVER_SESSION_REGISTRY_H_

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/util/mutex.h"
#include "server/model_repository.h"
#include "server/session.h"

namespace tdbn::server {

struct RegistryOptions {
  int max_sessions = 1000;
  int64_t idle_ttl_ns = int64_t{300} * 1000000000;
  SessionLimits limits;
  // Pacing loops (PacingLoop shards): loop 0 paces REALTIME sessions and those not streamed;
  // AS_FAST_AS_READ sessions are dealt in turn to loops 1 .. pacing_shards - 1 (see ShardFor).
  int pacing_shards = 1;
};

// One line per session event, e.g. "session 3f.. create model=walkrun seed=7".
using EventLog = std::function<void(const std::string& line)>;

class SessionRegistry {
 public:
  SessionRegistry(const ModelRepository* models, RegistryOptions options, EventLog log);

  // NOT_FOUND (model), INVALID_ARGUMENT (request), RESOURCE_EXHAUSTED (limit), UNAVAILABLE
  // (shutting down).
  absl::StatusOr<std::shared_ptr<Session>> Create(const v1::CreateSessionRequest& request,
                                                  int64_t now_ns);
  absl::StatusOr<std::shared_ptr<Session>> Get(absl::string_view id) const;
  // Removes the session; its attached stream (if any) is ended with CANCELLED.
  absl::StatusOr<int64_t> Close(absl::string_view id);
  // Evicts sessions idle (detached) for longer than the TTL. Returns how many.
  int EvictIdle(int64_t now_ns);
  // Refuses new sessions and ends every session's stream with `status`.
  void Shutdown(const absl::Status& status);

  // The loop to pace a session attached now with `pacing`. REALTIME frames are due together and
  // loop 0 shares each due tick among its threads as they are free, so that the last frame of the
  // tick is written soon (and sessions attached together go out in one message per tick);
  // AS_FAST_AS_READ sessions want as many frames as they can read, and loops of their own step
  // them without ever waiting for each other (one loop's wake would wait for its slowest thread)
  // or holding up a REALTIME tick: dealt in turn, also those of one attach_many call.
  int ShardFor(v1::Pacing pacing);
  static constexpr int kAllShards = -1;
  // The sessions paced by loop `shard`, or all of them.
  std::vector<std::shared_ptr<Session>> Snapshot(int shard = kAllShards) const;
  void LogEvent(const Session& session, absl::string_view event, absl::string_view detail = "");

  struct Totals {
    int sessions = 0;
    int attached = 0;
    int64_t created = 0;
    int64_t evicted = 0;
    int64_t frames_sent = 0;
    int64_t late_frames = 0;
  };
  Totals totals();
  const RegistryOptions& options() const { return options_; }
  // Where the sessions push themselves for their pacing loop (see Session::Create).
  const std::shared_ptr<SessionWakeups>& wakeups() const { return wakeups_; }

 private:
  const ModelRepository* const models_;
  const RegistryOptions options_;
  const EventLog log_;
  const std::shared_ptr<SessionWakeups> wakeups_;
  std::atomic<uint32_t> next_shard_{0};

  mutable tdbn::Mutex mu_;
  std::map<std::string, std::shared_ptr<Session>, std::less<>> sessions_ ABSL_GUARDED_BY(mu_);
  bool shutting_down_ ABSL_GUARDED_BY(mu_) = false;
  int64_t created_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t evicted_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t frames_sent_ ABSL_GUARDED_BY(mu_) = 0;  // of closed sessions plus reported deltas
  int64_t late_frames_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace tdbn::server

#endif  // TDBN_SERVER_SESSION_REGISTRY_H_
