#include "tools/cli/usage.h"

#include <string>

#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"

namespace tdbn::cli {

bool IsOwnFlagSource(absl::string_view source_file) {
  return !absl::StrContains(source_file, "absl/");
}

std::string RepositoryRelative(absl::string_view source_file) {
  // The build's absolute source paths say nothing to a user; "server/server_main.cc" does.
  for (absl::string_view top : {"server/", "client/", "tools/", "core/", "bench/", "tests/"}) {
    if (absl::StartsWith(source_file, top)) return std::string(source_file);
    const size_t at = source_file.rfind(absl::StrCat("/", top));
    if (at != absl::string_view::npos) return std::string(source_file.substr(at + 1));
  }
  return std::string(absl::StripPrefix(source_file, "/"));
}

void SetUsage(absl::string_view usage) {
  absl::FlagsUsageConfig config;
  config.contains_help_flags = IsOwnFlagSource;
  config.contains_helpshort_flags = IsOwnFlagSource;
  config.normalize_filename = RepositoryRelative;
  absl::SetFlagsUsageConfig(config);
  absl::SetProgramUsageMessage(usage);
}

}  // namespace tdbn::cli
