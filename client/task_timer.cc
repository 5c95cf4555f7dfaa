#include "client/task_timer.h"

#include <algorithm>
#include <chrono>

#if defined(__linux__)
#include <pthread.h>
#endif

namespace tdbn::client {

TaskTimer::TaskTimer() : loop_(std::make_shared<Loop>()), thread_([loop = loop_] { Run(*loop); }) {
#if defined(__linux__)
  // Named here rather than by the thread itself, so that it has its name once this returns.
  pthread_setname_np(thread_.native_handle(), kThreadName);
#endif
}

TaskTimer::~TaskTimer() {
  {
    std::lock_guard<std::mutex> lock(loop_->mu);
    loop_->stop = true;
    loop_->wake.notify_all();
    loop_->finished.notify_all();
  }
  if (OnTimerThread()) {
    thread_.detach();
  } else {
    thread_.join();
  }
}

TaskTimer::TaskId TaskTimer::After(absl::Duration delay, std::function<void()> task) {
  // Notified with the lock held: once it is released the task may run and destroy the timer.
  std::lock_guard<std::mutex> lock(loop_->mu);
  const TaskId id = loop_->next_id++;
  loop_->tasks.emplace(
      std::make_pair(std::chrono::steady_clock::now() + absl::ToChronoNanoseconds(delay), id),
      std::move(task));
  loop_->wake.notify_all();
  return id;
}

bool TaskTimer::Cancel(TaskId id) {
  if (id == 0) return false;
  std::function<void()> removed;  // destroyed outside the lock: it may hold references
  std::unique_lock<std::mutex> lock(loop_->mu);
  removed = loop_->TakeLocked(id);
  if (removed) return true;
  if (!OnTimerThread()) {
    loop_->finished.wait(lock, [&] { return loop_->stop || !loop_->RunningLocked(id); });
  }
  return false;
}

void TaskTimer::Await(TaskId id) {
  if (id == 0) return;
  std::unique_lock<std::mutex> lock(loop_->mu);
  if (OnTimerThread()) {
    if (std::function<void()> task = loop_->TakeLocked(id)) RunLocked(*loop_, lock, id, task);
    return;
  }
  loop_->finished.wait(lock, [&] {
    return loop_->stop || (!loop_->PendingLocked(id) && !loop_->RunningLocked(id));
  });
}

std::function<void()> TaskTimer::Loop::TakeLocked(TaskId id) {
  for (auto it = tasks.begin(); it != tasks.end(); ++it) {
    if (it->first.second == id) {
      std::function<void()> task = std::move(it->second);
      tasks.erase(it);
      return task;
    }
  }
  return nullptr;
}

bool TaskTimer::Loop::PendingLocked(TaskId id) const {
  return std::any_of(tasks.begin(), tasks.end(),
                     [id](const auto& entry) { return entry.first.second == id; });
}

bool TaskTimer::Loop::RunningLocked(TaskId id) const {
  return std::find(running.begin(), running.end(), id) != running.end();
}

void TaskTimer::RunLocked(Loop& loop, std::unique_lock<std::mutex>& lock, TaskId id,
                          std::function<void()>& task) {
  loop.running.push_back(id);
  lock.unlock();
  task();
  task = nullptr;  // drop captured references outside the lock, before saying it returned
  lock.lock();
  loop.running.pop_back();  // innermost: a task it ran inside (Await) has returned already
  loop.finished.notify_all();
}

void TaskTimer::Run(Loop& loop) {
  std::unique_lock<std::mutex> lock(loop.mu);
  while (!loop.stop) {
    if (loop.tasks.empty()) {
      loop.wake.wait(lock);
      continue;
    }
    auto first = loop.tasks.begin();
    // A copy: wait_until reads its deadline again after waking, and Cancel may erase the task
    // meanwhile.
    const std::chrono::steady_clock::time_point due = first->first.first;
    if (due > std::chrono::steady_clock::now()) {
      loop.wake.wait_until(lock, due);
      continue;
    }
    const TaskId id = first->first.second;
    std::function<void()> task = std::move(first->second);
    loop.tasks.erase(first);
    RunLocked(loop, lock, id, task);
  }
  // Tasks never run are destroyed outside the lock: they may hold references.
  auto left = std::move(loop.tasks);
  lock.unlock();
}

}  // namespace tdbn::client
