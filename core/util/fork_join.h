// ForkJoinPool: a fixed set of threads that, with the calling thread, run one function over a
// range of chunks and return when every chunk is done. Chunks are claimed one at a time by
// whichever participant is free, so a thread that the OS schedules late simply claims fewer: the
// caller never waits for a chunk nobody has started. The pacing loop steps its batch with it.
#ifndef TDBN_CORE_UTIL_FORK_JOIN_H_
#define TDBN_CORE_UTIL_FORK_JOIN_H_

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include "absl/functional/function_ref.h"
#include "core/util/mutex.h"

namespace tdbn {

class ForkJoinPool {
 public:
  // `size` participants including the caller (clamped to >= 1): size - 1 threads are started.
  explicit ForkJoinPool(int size);
  ~ForkJoinPool();  // joins the threads; no Run may be in progress
  ForkJoinPool(const ForkJoinPool&) = delete;
  ForkJoinPool& operator=(const ForkJoinPool&) = delete;

  int size() const { return static_cast<int>(threads_.size()) + 1; }

  // Runs fn(chunk, participant) once for every chunk in [0, chunks) and returns when all have
  // returned. `participant` in [0, size()) identifies the thread (0 = the caller), so fn can use
  // per-participant scratch; one participant runs its chunks one after another. One Run at a
  // time (callers serialise); fn must not call Run.
  void Run(int chunks, absl::FunctionRef<void(int chunk, int participant)> fn);

 private:
  using Fn = absl::FunctionRef<void(int, int)>;
  void Work(int participant);
  void Claim(const Fn& fn, int chunks, int participant);

  tdbn::Mutex mu_;
  tdbn::CondVar start_;
  tdbn::CondVar done_;
  int64_t generation_ ABSL_GUARDED_BY(mu_) = 0;
  const Fn* fn_ ABSL_GUARDED_BY(mu_) = nullptr;  // the job in progress, null between jobs
  int chunks_ ABSL_GUARDED_BY(mu_) = 0;
  int helping_ ABSL_GUARDED_BY(mu_) = 0;  // pool threads inside the job in progress
  bool stop_ ABSL_GUARDED_BY(mu_) = false;
  std::atomic<int> next_chunk_{0};
  std::vector<std::thread> threads_;
};

}  // namespace tdbn

#endif  // TDBN_CORE_UTIL_FORK_JOIN_H_
