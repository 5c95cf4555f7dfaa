#include "tools/cli/grpc_exit.h"

#include <grpc/grpc.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <system_error>
#include <thread>

#include "absl/time/clock.h"

namespace tdbn::cli {

int ThreadCount() {
  std::error_code error;
  std::filesystem::directory_iterator tasks("/proc/self/task", error);
  if (error) return -1;
  int n = 0;
  for (; tasks != std::filesystem::directory_iterator(); tasks.increment(error)) ++n;
  if (error) return -1;
  return n;
}

int BaselineThreadCount() {
  std::thread([] {}).join();
  return ThreadCount();
}

bool AwaitGrpcShutdown(absl::Duration limit, int threads) {
  const absl::Time deadline = absl::Now() + limit;
  // gRPC's clean-up thread holds the lock grpc_is_initialized takes while it cleans up, and ends
  // after it lets go: the thread count says when it has.
  while (grpc_is_initialized() || (threads >= 0 && ThreadCount() > threads)) {
    if (absl::Now() >= deadline) return false;
    absl::SleepFor(absl::Milliseconds(2));
  }
  return true;
}

int RunThenAwaitGrpcShutdown(absl::FunctionRef<int()> run, absl::Duration limit) {
  const int threads = BaselineThreadCount();
  const int exit_code = run();
  if (!AwaitGrpcShutdown(limit, threads)) {
    std::fflush(nullptr);
    std::_Exit(exit_code);
  }
  return exit_code;
}

}  // namespace tdbn::cli
