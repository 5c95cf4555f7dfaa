// SessionWakeups: the sessions whose pacing may have changed outside the pacing loops (a stream
// attached, a resume, a reader made room), handed from any thread to the loop that paces them,
// which then looks at those sessions only instead of scanning all of them. One list per loop
// (shard): a session is paced by one loop at a time and pushes itself to that loop's list.
#ifndef TDBN_SERVER_SESSION_WAKEUPS_H_
#define TDBN_SERVER_SESSION_WAKEUPS_H_

#include <algorithm>
#include <functional>
#include <memory>
#include <utility>
#include <vector>

#include "core/util/mutex.h"

namespace tdbn::server {

class Session;

class SessionWakeups {
 public:
  explicit SessionWakeups(int shards = 1)
      : num_shards_(std::max(shards, 1)), shards_(new Shard[num_shards_]) {}

  int shards() const { return num_shards_; }

  // Thread-safe. Calls the shard's listener (outside the lock) when its list goes from empty to
  // non-empty, so a sleeping loop is woken once per batch of pushes.
  void Push(int shard, std::weak_ptr<Session> session) {
    Shard& s = shards_[shard];
    bool first;
    std::function<void()> listener;
    {
      tdbn::MutexLock lock(&s.mu);
      first = s.pending.empty();
      s.pending.push_back(std::move(session));
      if (first) listener = s.listener;
    }
    if (listener) listener();
  }

  // Moves the shard's pending sessions into `out` (cleared first).
  void TakeAll(int shard, std::vector<std::weak_ptr<Session>>* out) {
    out->clear();
    Shard& s = shards_[shard];
    tdbn::MutexLock lock(&s.mu);
    out->swap(s.pending);
  }

  bool empty(int shard) {
    Shard& s = shards_[shard];
    tdbn::MutexLock lock(&s.mu);
    return s.pending.empty();
  }

  void SetListener(int shard, std::function<void()> listener) {
    Shard& s = shards_[shard];
    tdbn::MutexLock lock(&s.mu);
    s.listener = std::move(listener);
  }

 private:
  struct Shard {
    tdbn::Mutex mu;
    std::vector<std::weak_ptr<Session>> pending ABSL_GUARDED_BY(mu);
    std::function<void()> listener ABSL_GUARDED_BY(mu);
  };
  const int num_shards_;
  const std::unique_ptr<Shard[]> shards_;
};

}  // namespace tdbn::server

#endif  // TDBN_SERVER_SESSION_WAKEUPS_H_
