// For a gRPC program's main: returns only once gRPC has finished shutting down and the threads it
// started are gone, so that exit()'s static destructors never run under one of them.
//
// Why: the last reference to gRPC may be dropped on one of gRPC's threads after main is done with
// it (a channel to an unreachable server holds one until its reconnect backoff timer fires, ~100 ms
// later), and gRPC then cleans up on a detached thread of its own, which is still ending (its
// thread-local state) after gRPC reports itself shut down. If main returns meanwhile, that thread
// runs against the static destructors (AddressSanitizer: a double free in it).
#ifndef TDBN_TOOLS_CLI_GRPC_EXIT_H_
#define TDBN_TOOLS_CLI_GRPC_EXIT_H_

#include "absl/functional/function_ref.h"
#include "absl/time/time.h"

namespace tdbn::cli {

// Runs `run` (main's body, which destroys every gRPC object it makes and joins its own threads)
// and returns its exit code once AwaitGrpcShutdown says the process is back to the threads it had
// before `run` (BaselineThreadCount). Should gRPC or a thread still be running after `limit`, the
// process ends there with the exit code (stdio flushed) without running static destructors.
int RunThenAwaitGrpcShutdown(absl::FunctionRef<int()> run, absl::Duration limit = absl::Seconds(5));

// Threads of this process now (Linux: /proc/self/task), or -1 where that is not known.
int ThreadCount();

// ThreadCount() after making and joining one thread first, so that a thread a sanitizer starts
// along with a program's first (ThreadSanitizer's background thread) is counted in it.
int BaselineThreadCount();

// Whether, within `limit`, gRPC shut down (at once if it never started) and the process came down
// to at most `threads` threads (a sanitizer's own thread counts; -1 = check gRPC's state only).
bool AwaitGrpcShutdown(absl::Duration limit, int threads = 1);

}  // namespace tdbn::cli

#endif  // TDBN_TOOLS_CLI_GRPC_EXIT_H_
