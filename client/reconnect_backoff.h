// The re-attach schedule of a client stream whose call broke: how many consecutive attempts it
// makes before giving up, and the wait before each (doubling from the initial backoff to the
// maximum, back to the initial one after an attempt that got through). MotionStream and
// MultiStream keep one each, under the stream's mutex.
#ifndef TDBN_CLIENT_RECONNECT_BACKOFF_H_
#define TDBN_CLIENT_RECONNECT_BACKOFF_H_

#include <algorithm>
#include <optional>

#include "absl/time/time.h"

namespace tdbn::client {

class ReconnectBackoff {
 public:
  ReconnectBackoff() = default;  // no attempts
  ReconnectBackoff(int max_attempts, absl::Duration initial, absl::Duration max)
      : max_attempts_(max_attempts), initial_(initial), max_(max), next_(initial) {}

  // After a failure: the wait before the next attempt, or nullopt once max_attempts consecutive
  // attempts have failed.
  std::optional<absl::Duration> NextDelay() {
    if (failures_ >= max_attempts_) return std::nullopt;
    ++failures_;
    const absl::Duration delay = next_;
    next_ = std::min(next_ * 2, max_);
    return delay;
  }
  // An attempt got through (the server's Attached).
  void Attached() {
    failures_ = 0;
    next_ = initial_;
  }
  int failures() const { return failures_; }
  int max_attempts() const { return max_attempts_; }

 private:
  int max_attempts_ = 0;
  absl::Duration initial_, max_, next_;
  int failures_ = 0;
};

}  // namespace tdbn::client

#endif  // TDBN_CLIENT_RECONNECT_BACKOFF_H_
