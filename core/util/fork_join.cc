#include "core/util/fork_join.h"

#include <algorithm>

namespace tdbn {

ForkJoinPool::ForkJoinPool(int size) {
  for (int p = 1; p < size; ++p) threads_.emplace_back([this, p] { Work(p); });
}

ForkJoinPool::~ForkJoinPool() {
  {
    tdbn::MutexLock lock(&mu_);
    stop_ = true;
  }
  start_.SignalAll();
  for (std::thread& t : threads_) t.join();
}

void ForkJoinPool::Claim(const Fn& fn, int chunks, int participant) {
  for (int c = next_chunk_.fetch_add(1, std::memory_order_relaxed); c < chunks;
       c = next_chunk_.fetch_add(1, std::memory_order_relaxed)) {
    fn(c, participant);
  }
}

void ForkJoinPool::Run(int chunks, absl::FunctionRef<void(int, int)> fn) {
  if (chunks <= 0) return;
  if (chunks == 1 || threads_.empty()) {
    for (int c = 0; c < chunks; ++c) fn(c, 0);
    return;
  }
  {
    tdbn::MutexLock lock(&mu_);
    next_chunk_.store(0, std::memory_order_relaxed);
    fn_ = &fn;
    chunks_ = chunks;
    ++generation_;
  }
  // Wake only as many threads as there are chunks for besides the caller's first: a wake of a
  // few chunks on a many-core machine should not get every thread out of bed.
  const int helpers = std::min(chunks - 1, static_cast<int>(threads_.size()));
  for (int i = 0; i < helpers; ++i) start_.Signal();
  Claim(fn, chunks, 0);
  // Every chunk is claimed: wait only for those pool threads are still running.
  tdbn::MutexLock lock(&mu_);
  while (helping_ > 0) done_.Wait(&mu_);
  fn_ = nullptr;  // a thread waking from now on finds no job and goes back to sleep
}

void ForkJoinPool::Work(int participant) {
  int64_t seen = 0;
  for (;;) {
    const Fn* fn;
    int chunks;
    {
      tdbn::MutexLock lock(&mu_);
      while (!stop_ && (generation_ == seen || fn_ == nullptr)) {
        seen = generation_;
        start_.Wait(&mu_);
      }
      if (stop_) return;
      seen = generation_;
      fn = fn_;
      chunks = chunks_;
      ++helping_;  // under mu_: Run cannot finish the job without waiting for this thread
    }
    Claim(*fn, chunks, participant);
    tdbn::MutexLock lock(&mu_);
    if (--helping_ == 0) done_.Signal();
  }
}

}  // namespace tdbn
