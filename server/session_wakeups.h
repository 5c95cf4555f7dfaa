// SessionWakeups: the sessions whose pacing may have changed outside the pacing loop (a stream
// attached, a resume, a reader made room), handed from any thread to the loop, which then looks
// at those sessions only instead of scanning all of them.
#ifndef TDBN_SERVER_SESSION_WAKEUPS_H_
#define TDBN_SERVER_SESSION_WAKEUPS_H_

#include <functional>
#include <memory>
#include <utility>
#include <vector>

#include "core/util/mutex.h"

namespace tdbn::server {

class Session;

class SessionWakeups {
 public:
  // Thread-safe. Calls the listener (outside the lock) when the list goes from empty to
  // non-empty, so a sleeping loop is woken once per batch of pushes.
  void Push(std::weak_ptr<Session> session) {
    bool first;
    std::function<void()> listener;
    {
      tdbn::MutexLock lock(&mu_);
      first = pending_.empty();
      pending_.push_back(std::move(session));
      if (first) listener = listener_;
    }
    if (listener) listener();
  }

  // Moves the pending sessions into `out` (cleared first).
  void TakeAll(std::vector<std::weak_ptr<Session>>* out) {
    out->clear();
    tdbn::MutexLock lock(&mu_);
    out->swap(pending_);
  }

  bool empty() {
    tdbn::MutexLock lock(&mu_);
    return pending_.empty();
  }

  void SetListener(std::function<void()> listener) {
    tdbn::MutexLock lock(&mu_);
    listener_ = std::move(listener);
  }

 private:
  tdbn::Mutex mu_;
  std::vector<std::weak_ptr<Session>> pending_ ABSL_GUARDED_BY(mu_);
  std::function<void()> listener_ ABSL_GUARDED_BY(mu_);
};

}  // namespace tdbn::server

#endif  // TDBN_SERVER_SESSION_WAKEUPS_H_
