// One thread that runs the client library's delayed tasks (a broken stream's re-attach after its
// backoff, a stream's on_done), so that gRPC's callback threads never sleep or run user code.
// A task is cancelled or awaited by its id; both wait for a task running on another thread, so
// that once they return the task can no longer touch what the caller is about to destroy.
#ifndef TDBN_CLIENT_TASK_TIMER_H_
#define TDBN_CLIENT_TASK_TIMER_H_

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "absl/time/time.h"

namespace tdbn::client {

class TaskTimer {
 public:
  using TaskId = uint64_t;                             // 0 is no task
  static constexpr char kThreadName[] = "tdbn-timer";  // on Linux, as top and gdb show it

  TaskTimer();
  // Tasks not yet run are dropped unrun. Destroyed by one of its own tasks (user code dropping
  // the last reference to the client), the thread is detached and ends by itself.
  ~TaskTimer();
  TaskTimer(const TaskTimer&) = delete;
  TaskTimer& operator=(const TaskTimer&) = delete;

  // Runs `task` on the timer's thread once `delay` has passed; tasks due at the same time run in
  // the order they were added.
  TaskId After(absl::Duration delay, std::function<void()> task);

  // Removes `id` if it has not started (true). If it is running on another thread, waits until
  // it has returned (false). Unknown, finished or 0: false at once.
  bool Cancel(TaskId id);

  // Returns once `id` has run. On the timer's own thread it does not wait: a task that has not
  // started is run there and then, and one that is running (the caller's own) is left running.
  void Await(TaskId id);

  bool OnTimerThread() const { return std::this_thread::get_id() == thread_.get_id(); }

 private:
  // Shared with the thread: a task may destroy this object, and the loop reads its state after.
  struct Loop {
    std::mutex mu;
    std::condition_variable wake;      // a task was added, or stop
    std::condition_variable finished;  // a task returned
    // Keyed by (due, id): ids grow, so equal due times keep their order.
    std::map<std::pair<std::chrono::steady_clock::time_point, TaskId>, std::function<void()>> tasks;
    std::vector<TaskId> running;  // innermost last (Await runs tasks inside a task)
    TaskId next_id = 1;
    bool stop = false;

    // The pending task `id`, taken out of `tasks`; empty if there is none.
    std::function<void()> TakeLocked(TaskId id);
    bool PendingLocked(TaskId id) const;
    bool RunningLocked(TaskId id) const;
  };

  static void Run(Loop& loop);
  // Runs `task` with `lock` released, as `id` in `loop.running` until it has returned and its
  // captures are destroyed; then wakes those waiting in Cancel and Await.
  static void RunLocked(Loop& loop, std::unique_lock<std::mutex>& lock, TaskId id,
                        std::function<void()>& task);

  const std::shared_ptr<Loop> loop_;
  std::thread thread_;
};

}  // namespace tdbn::client

#endif  // TDBN_CLIENT_TASK_TIMER_H_
