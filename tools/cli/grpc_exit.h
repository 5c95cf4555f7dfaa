// For a gRPC program's main: returns only once gRPC has finished shutting down and its threads
// are gone, so that exit()'s static destructors never run under one of them.
//
// Why: the last reference to gRPC may be dropped on one of gRPC's threads after main is done with
// it (a channel to an unreachable server holds one until its reconnect backoff timer fires, ~100 ms
// later), and gRPC then cleans up on a detached thread of its own, which is still ending (its
// thread-local state) after gRPC reports itself shut down. If main returns meanwhile, that thread
// runs against the static destructors (AddressSanitizer: a double free in it).
#ifndef TDBN_TOOLS_CLI_GRPC_EXIT_H_
#define TDBN_TOOLS_CLI_GRPC_EXIT_H_

#include "absl/time/time.h"

namespace tdbn::cli {

// Call with main's exit code once every gRPC object the program made is destroyed and its own
// threads are joined; returns it. Waits up to `limit` (AwaitGrpcShutdown); should gRPC or another
// thread still be running then, the process ends there with `exit_code` (stdio flushed) without
// running static destructors.
int ExitAfterGrpcShutdown(int exit_code, absl::Duration limit = absl::Seconds(5));

// Whether, within `limit`, gRPC shut down (at once if it never started) and the calling thread
// became the process's only one (Linux: /proc/self/task; elsewhere only gRPC's state is known).
bool AwaitGrpcShutdown(absl::Duration limit);

}  // namespace tdbn::cli

#endif  // TDBN_TOOLS_CLI_GRPC_EXIT_H_
