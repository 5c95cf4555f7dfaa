// Abseil mutex settings for tdbn's programs. Debian's abseil is built without NDEBUG, so by
// default every absl::Mutex lock (gRPC's own locks included) runs a deadlock check that takes one
// process-wide lock; a release program should not pay for that.
#ifndef TDBN_TOOLS_CLI_MUTEX_SETTINGS_H_
#define TDBN_TOOLS_CLI_MUTEX_SETTINGS_H_

namespace tdbn::cli {

// In builds with NDEBUG, turns abseil's mutex deadlock detection off; builds without it (debug,
// sanitizers) keep it as the debugging aid it is. Measured at 1,000 REALTIME streams: tdbn-server
// 96-98 % of a core instead of 101-106 %. Call at the top of main, before any thread starts.
void UseReleaseMutexSettings();

}  // namespace tdbn::cli

#endif  // TDBN_TOOLS_CLI_MUTEX_SETTINGS_H_
