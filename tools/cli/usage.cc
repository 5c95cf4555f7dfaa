#include "tools/cli/usage.h"

#include <algorithm>
#include <cstdlib>
#include <iostream>
#include <string>
#include <tuple>
#include <vector>

#include "absl/flags/commandlineflag.h"
#include "absl/flags/parse.h"
#include "absl/flags/reflection.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/strings/match.h"
#include "absl/strings/str_split.h"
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

namespace {

constexpr int kLineWidth = 80;  // abseil's --help layout: 80 columns, 4 + 2 spaces of indent

// The build's absolute source paths say nothing to a user; "server/server_main.cc" does.
std::string DisplayedFilename(absl::string_view source_file) {
  return RepositoryRelative(source_file, TDBN_SOURCE_DIR);
}

// "--name (help); default: value;" wrapped at word boundaries, as abseil lays out one flag.
void PrintFlag(const absl::CommandLineFlag& flag, std::ostream& out) {
  std::string default_value = flag.DefaultValue();
  if (flag.IsOfType<std::string>()) default_value = "\"" + default_value + "\"";
  const std::string text =
      "--" + std::string(flag.Name()) + " (" + flag.Help() + "); default: " + default_value + ";";
  std::string line = "    ";
  bool line_has_word = false;
  for (absl::string_view word : absl::StrSplit(text, absl::ByAnyChar(" \n"), absl::SkipEmpty())) {
    if (line_has_word && line.size() + 1 + word.size() > kLineWidth) {
      out << line << "\n";
      line = "      ";
      line_has_word = false;
    }
    if (line_has_word) line += ' ';
    line.append(word.data(), word.size());
    line_has_word = true;
  }
  out << line << "\n";
}

bool Selected(const HelpRequest& request, const absl::CommandLineFlag& flag) {
  if (flag.IsRetired()) return false;
  if (request.kind == HelpRequest::Kind::kOwn && !IsOwnFlagSource(flag.Filename())) return false;
  if (request.match.empty()) return true;
  return absl::StrContains(flag.Name(), request.match) ||
         absl::StrContains(flag.Help(), request.match) ||
         absl::StrContains(DisplayedFilename(flag.Filename()), request.match);
}

}  // namespace

std::vector<std::string> UnderscoreFlagNames(const std::vector<std::string>& args) {
  std::vector<std::string> out = args;
  for (size_t i = 1; i < out.size(); ++i) {
    std::string& arg = out[i];
    if (arg == "--") break;
    if (arg.size() <= 2 || arg.compare(0, 2, "--") != 0) continue;
    std::replace(arg.begin() + 2, std::find(arg.begin() + 2, arg.end(), '='), '-', '_');
  }
  return out;
}

HelpRequest FindHelpRequest(const std::vector<std::string>& args) {
  for (size_t i = 1; i < args.size(); ++i) {
    absl::string_view arg = args[i];
    if (arg == "--") break;
    // abseil takes -flag as well as --flag.
    if (!absl::ConsumePrefix(&arg, "--")) absl::ConsumePrefix(&arg, "-");
    if (arg == "help" || arg == "helpshort") return {HelpRequest::Kind::kOwn, ""};
    if (arg == "helpfull") return {HelpRequest::Kind::kAll, ""};
    if (absl::ConsumePrefix(&arg, "help=")) {
      // As abseil: a substring selects from all the flags, abseil's included.
      return {HelpRequest::Kind::kAll, std::string(arg)};
    }
  }
  return {};
}

void PrintHelp(absl::string_view program, const HelpRequest& request, std::ostream& out) {
  const size_t slash = program.rfind('/');
  if (slash != absl::string_view::npos) program.remove_prefix(slash + 1);
  out << program << ": " << absl::ProgramUsageMessage() << "\n";
  // (shown file, name, flag): sorted, grouped by file as abseil lists them.
  std::vector<std::tuple<std::string, absl::string_view, const absl::CommandLineFlag*>> flags;
  for (const auto& [name, flag] : absl::GetAllFlags()) {
    if (Selected(request, *flag))
      flags.emplace_back(DisplayedFilename(flag->Filename()), name, flag);
  }
  std::sort(flags.begin(), flags.end());
  const std::string* file = nullptr;
  for (const auto& [flag_file, name, flag] : flags) {
    if (file == nullptr || flag_file != *file) {
      file = &flag_file;
      out << "\n  Flags from " << flag_file << ":\n";
    }
    PrintFlag(*flag, out);
  }
  if (flags.empty()) out << "\n  No flags matched.\n";
  if (request.kind == HelpRequest::Kind::kOwn) {
    out << "\nTry --helpfull for every flag, abseil's included, or --help=SUBSTRING for the flags "
           "whose\nname, help or file contains SUBSTRING.\n";
  }
}

std::vector<std::string> ParseCommandLine(int argc, char* argv[]) {
  std::vector<std::string> args =
      UnderscoreFlagNames(std::vector<std::string>(argv, argv + std::max(argc, 0)));
  if (const HelpRequest help = FindHelpRequest(args); help.kind != HelpRequest::Kind::kNone) {
    PrintHelp(args.empty() ? "" : args[0], help, std::cout);
    std::cout.flush();
    std::exit(0);
  }
  std::vector<char*> pointers;
  for (std::string& arg : args) pointers.push_back(arg.data());
  pointers.push_back(nullptr);  // as argv[argc]
  const std::vector<char*> positional =
      absl::ParseCommandLine(static_cast<int>(args.size()), pointers.data());
  return std::vector<std::string>(positional.begin(), positional.end());
}

void SetUsage(absl::string_view usage) {
  // --help and --helpshort never reach abseil (ParseCommandLine answers them), so only the file
  // names of the rest (--helpon, --helpmatch) are abseil's to show.
  absl::FlagsUsageConfig config;
  config.normalize_filename = DisplayedFilename;
  absl::SetFlagsUsageConfig(config);
  absl::SetProgramUsageMessage(usage);
}

}  // namespace tdbn::cli
