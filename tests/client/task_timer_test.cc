// TaskTimer runs tasks in due order, and its Cancel and Await return only once a task can no
// longer run or touch the caller's objects: what lets a stream hold no reference in its tasks.
#include "client/task_timer.h"

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <vector>

#include "absl/time/clock.h"
#include "gtest/gtest.h"

namespace tdbn::client {
namespace {

// Notification over std::mutex: Debian's abseil has no ThreadSanitizer hooks, so TSan would
// not see the order it makes (core/util/mutex.h).
class Notification {
 public:
  void Notify() {
    std::lock_guard<std::mutex> lock(mu_);  // held: the waiter may destroy this once woken
    notified_ = true;
    cv_.notify_all();
  }
  void WaitForNotification() {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return notified_; });
  }
  bool WaitForNotificationWithTimeout(absl::Duration timeout) {
    std::unique_lock<std::mutex> lock(mu_);
    return cv_.wait_for(lock, absl::ToChronoNanoseconds(timeout), [&] { return notified_; });
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  bool notified_ = false;
};

TEST(TaskTimerTest, RunsTasksInDueOrderAndSameTimesInOrderAdded) {
  TaskTimer timer;
  std::mutex mu;
  std::vector<int> order;
  Notification last;
  auto record = [&](int n) {
    return [&, n] {
      std::lock_guard<std::mutex> lock(mu);
      order.push_back(n);
    };
  };
  timer.After(absl::Milliseconds(60), [&] {
    record(4)();
    last.Notify();
  });
  timer.After(absl::Milliseconds(20), record(2));
  timer.After(absl::ZeroDuration(), record(0));
  timer.After(absl::ZeroDuration(), record(1));
  timer.After(absl::Milliseconds(20), record(3));
  ASSERT_TRUE(last.WaitForNotificationWithTimeout(absl::Seconds(10)));
  std::lock_guard<std::mutex> lock(mu);
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3, 4}));
}

TEST(TaskTimerTest, CancelDropsATaskNotStartedAndReleasesWhatItHolds) {
  TaskTimer timer;
  auto held = std::make_shared<int>(7);
  std::weak_ptr<int> watch = held;
  std::atomic<bool> ran{false};
  const TaskTimer::TaskId id =
      timer.After(absl::Seconds(30), [held = std::move(held), &ran] { ran = true; });
  EXPECT_TRUE(timer.Cancel(id));
  EXPECT_TRUE(watch.expired());
  EXPECT_FALSE(timer.Cancel(id));  // gone already
  EXPECT_FALSE(timer.Cancel(0));
  EXPECT_FALSE(ran);
}

// The timer waits for the first task's time; cancelling that task and adding another wakes it
// with the first one gone (ASan saw it read the cancelled task's time after waking).
TEST(TaskTimerTest, CancellingTheTaskTheTimerWaitsForLeavesItWaitingForTheNext) {
  TaskTimer timer;
  std::atomic<bool> first_ran{false};
  Notification second_ran;
  const TaskTimer::TaskId first = timer.After(absl::Seconds(30), [&] { first_ran = true; });
  absl::SleepFor(absl::Milliseconds(50));  // the timer thread is waiting for it by now
  EXPECT_TRUE(timer.Cancel(first));
  timer.After(absl::Milliseconds(10), [&] { second_ran.Notify(); });
  EXPECT_TRUE(second_ran.WaitForNotificationWithTimeout(absl::Seconds(10)));
  EXPECT_FALSE(first_ran);
}

TEST(TaskTimerTest, CancelWaitsForATaskRunningOnTheTimerThread) {
  TaskTimer timer;
  Notification started;
  std::atomic<bool> returned{false};
  const TaskTimer::TaskId id = timer.After(absl::ZeroDuration(), [&] {
    started.Notify();
    absl::SleepFor(absl::Milliseconds(200));
    returned = true;
  });
  ASSERT_TRUE(started.WaitForNotificationWithTimeout(absl::Seconds(10)));
  EXPECT_FALSE(timer.Cancel(id));  // too late to drop it ...
  EXPECT_TRUE(returned);           // ... so it waited until the task was done
}

TEST(TaskTimerTest, AwaitWaitsForAPendingTaskToRun) {
  TaskTimer timer;
  std::atomic<bool> ran{false};
  const TaskTimer::TaskId id = timer.After(absl::Milliseconds(100), [&] {
    absl::SleepFor(absl::Milliseconds(50));
    ran = true;
  });
  timer.Await(id);
  EXPECT_TRUE(ran);
  timer.Await(id);  // finished: at once
  timer.Await(0);
}

TEST(TaskTimerTest, OnItsOwnThreadAwaitRunsAPendingTaskAndNeverWaitsForItself) {
  TaskTimer timer;
  std::atomic<bool> later_ran{false};
  std::atomic<bool> later_ran_inside{false};
  Notification done;
  const TaskTimer::TaskId later = timer.After(absl::Seconds(30), [&] { later_ran = true; });
  TaskTimer::TaskId self = 0;
  Notification self_known;
  self = timer.After(absl::ZeroDuration(), [&] {
    EXPECT_TRUE(timer.OnTimerThread());
    self_known.WaitForNotification();
    timer.Await(self);   // its own: returns
    timer.Cancel(self);  // likewise
    timer.Await(later);  // not started: run here, 30 s early
    later_ran_inside = later_ran.load();
    done.Notify();
  });
  self_known.Notify();
  ASSERT_TRUE(done.WaitForNotificationWithTimeout(absl::Seconds(10)));
  EXPECT_TRUE(later_ran_inside);
  EXPECT_FALSE(timer.OnTimerThread());
}

TEST(TaskTimerTest, DestroyingDropsTasksNotRunAndReleasesWhatTheyHold) {
  auto held = std::make_shared<int>(1);
  std::weak_ptr<int> watch = held;
  std::atomic<bool> ran{false};
  {
    TaskTimer timer;
    timer.After(absl::Seconds(30), [held = std::move(held), &ran] { ran = true; });
  }
  EXPECT_TRUE(watch.expired());
  EXPECT_FALSE(ran);
}

TEST(TaskTimerTest, ATaskMayDestroyTheTimerItRunsOn) {
  auto timer = std::make_shared<TaskTimer>();
  Notification destroyed;
  std::weak_ptr<TaskTimer> watch = timer;
  // The task owns the last reference: the timer's destructor runs on the timer's own thread.
  std::shared_ptr<TaskTimer>* owner = new std::shared_ptr<TaskTimer>(timer);
  timer.reset();
  (*owner)->After(absl::ZeroDuration(), [owner, &destroyed] {
    delete owner;
    destroyed.Notify();
  });
  ASSERT_TRUE(destroyed.WaitForNotificationWithTimeout(absl::Seconds(10)));
  EXPECT_TRUE(watch.expired());
}

}  // namespace
}  // namespace tdbn::client
