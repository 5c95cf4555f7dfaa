#include "tools/cli/grpc_exit.h"

#include <grpc/grpc.h>

#include <cstdio>
#include <cstdlib>

#include "absl/time/clock.h"

namespace tdbn::cli {

bool AwaitGrpcShutdown(absl::Duration limit) {
  const absl::Time deadline = absl::Now() + limit;
  while (grpc_is_initialized()) {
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
