#include "tools/cli/grpc_exit.h"

#include <grpc/grpc.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <system_error>

#include "absl/time/clock.h"

namespace tdbn::cli {
namespace {

// Threads of this process, or -1 where /proc does not say.
int ThreadCount() {
  std::error_code error;
  std::filesystem::directory_iterator tasks("/proc/self/task", error);
  if (error) return -1;
  int n = 0;
  for (; tasks != std::filesystem::directory_iterator(); tasks.increment(error)) ++n;
  if (error) return -1;
  return n;
}

}  // namespace

bool AwaitGrpcShutdown(absl::Duration limit) {
  const absl::Time deadline = absl::Now() + limit;
  // gRPC's clean-up thread holds the lock grpc_is_initialized takes while it cleans up, and ends
  // after it lets go: the thread count says when it has.
  while (grpc_is_initialized() || ThreadCount() > 1) {
    if (absl::Now() >= deadline) return false;
    absl::SleepFor(absl::Milliseconds(2));
  }
  return true;
}

int ExitAfterGrpcShutdown(int exit_code, absl::Duration limit) {
  if (!AwaitGrpcShutdown(limit)) {
    std::fflush(nullptr);
    std::_Exit(exit_code);
  }
  return exit_code;
}

}  // namespace tdbn::cli
