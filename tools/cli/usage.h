// Command-line setup shared by the tdbn programs: the usage line, parsing the flags, and `--help`
// listing the program's own flags.
#ifndef TDBN_TOOLS_CLI_USAGE_H_
#define TDBN_TOOLS_CLI_USAGE_H_

#include <ostream>
#include <string>
#include <vector>

#include "absl/strings/string_view.h"

namespace tdbn::cli {

// Sets the usage message, and the file names abseil's own help flags (--helpon, --helpmatch, which
// ParseCommandLine below leaves to it) show: relative to the repository. Call once at the top of
// main, before ParseCommandLine.
void SetUsage(absl::string_view usage);

// absl::ParseCommandLine with what users of GNU-style tools expect: `--flag-name` works as well as
// `--flag_name`, and --help, --helpshort, --help=SUBSTRING and --helpfull print to stdout and exit
// 0 (abseil prints the same and exits 1). Returns the positional arguments, argv[0] first. Call
// after SetUsage.
std::vector<std::string> ParseCommandLine(int argc, char* argv[]);

// `args` (argv, argv[0] first) with `--flag-name[=v]` as `--flag_name[=v]` (abseil's names cannot
// hold '-'); arguments after "--" and ones not starting with "--" are left as they are.
std::vector<std::string> UnderscoreFlagNames(const std::vector<std::string>& args);

// What --help asks for: kNone when `args` (argv, argv[0] first) has no help flag before "--".
struct HelpRequest {
  enum class Kind { kNone, kOwn, kAll };
  Kind kind = Kind::kNone;
  std::string match;  // --help=SUBSTRING: only flags whose name, help or file contains it
};
HelpRequest FindHelpRequest(const std::vector<std::string>& args);

// Writes "<program's file name>: <usage message>" and the flags `request` selects, in abseil's
// --help layout.
void PrintHelp(absl::string_view program, const HelpRequest& request, std::ostream& out);

// Whether --help lists a flag defined in `source_file` (exposed for the test). Abseil's own --help
// lists only flags from a file named after the binary (tdbn-server.cc), which none of ours is.
bool IsOwnFlagSource(absl::string_view source_file);

// `source_file` relative to `source_dir` (the repository the program was built from:
// "/src/tdbn/server/x.cc", "/src/tdbn" -> "server/x.cc"), as --help names the file a flag comes
// from; a file outside it keeps its path, less a leading '/'.
std::string RepositoryRelative(absl::string_view source_file, absl::string_view source_dir);

}  // namespace tdbn::cli

#endif  // TDBN_TOOLS_CLI_USAGE_H_
