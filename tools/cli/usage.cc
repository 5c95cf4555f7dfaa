#include "tools/cli/usage.h"

#include <string>

#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/strings/match.h"
#include "absl/strings/strip.h"

namespace tdbn::cli {

bool IsOwnFlagSource(absl::string_view source_file) {
  return !absl::StrContains(source_file, "absl/");
}

std::string RepositoryRelative(absl::string_view source_file, absl::string_view source_dir) {
  absl::string_view relative = source_file;
  if (!source_dir.empty() && absl::ConsumePrefix(&relative, source_dir) &&
      (source_dir.back() == '/' || absl::ConsumePrefix(&relative, "/"))) {
    return std::string(relative);
  }
  return std::string(absl::StripPrefix(source_file, "/"));
}

void SetUsage(absl::string_view usage) {
  absl::FlagsUsageConfig config;
  config.contains_help_flags = IsOwnFlagSource;
  config.contains_helpshort_flags = IsOwnFlagSource;
  // The build's absolute source paths say nothing to a user; "server/server_main.cc" does.
  config.normalize_filename = [](absl::string_view file) {
    return RepositoryRelative(file, TDBN_SOURCE_DIR);
  };
  absl::SetFlagsUsageConfig(config);
  absl::SetProgramUsageMessage(usage);
}

}  // namespace tdbn::cli
