// Command-line setup shared by the tdbn programs: the usage line, and `--help` listing the
// program's own flags.
#ifndef TDBN_TOOLS_CLI_USAGE_H_
#define TDBN_TOOLS_CLI_USAGE_H_

#include <string>

#include "absl/strings/string_view.h"

namespace tdbn::cli {

// Sets the usage message and makes --help and --helpshort list the flags defined in tdbn's own
// sources (abseil's are left to --helpfull). Abseil's default lists only flags from a file named
// after the binary (tdbn-server.cc, tdbn-server_main.cc), which none of ours is, so --help listed
// no flag at all. Call once at the top of main, before absl::ParseCommandLine.
void SetUsage(absl::string_view usage);

// Whether --help lists a flag defined in `source_file` (exposed for the test).
bool IsOwnFlagSource(absl::string_view source_file);

// `source_file` relative to `source_dir` (the repository the program was built from:
// "/src/tdbn/server/x.cc", "/src/tdbn" -> "server/x.cc"), as --help names the file a flag comes
// from; a file outside it keeps its path, less a leading '/'.
std::string RepositoryRelative(absl::string_view source_file, absl::string_view source_dir);

}  // namespace tdbn::cli

#endif  // TDBN_TOOLS_CLI_USAGE_H_
