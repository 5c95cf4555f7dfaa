#include "tools/cli/usage.h"

#include <filesystem>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/common/subprocess.h"

namespace tdbn::cli {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

TEST(UsageTest, OwnSourcesAreListedAbseilsAreNot) {
  EXPECT_TRUE(IsOwnFlagSource("/src/tdbn/server/server_main.cc"));
  EXPECT_TRUE(IsOwnFlagSource("client/connection_flags.cc"));
  EXPECT_FALSE(IsOwnFlagSource("./absl/flags/parse.cc"));
  EXPECT_FALSE(IsOwnFlagSource("/build/absl/flags/internal/usage.cc"));
}

TEST(UsageTest, PathsAreShownFromTheRepositoryTop) {
  EXPECT_EQ(RepositoryRelative("/work/main/server/server_main.cc", "/work/main"),
            "server/server_main.cc");
  EXPECT_EQ(RepositoryRelative("/work/main/server/server_main.cc", "/work/main/"),
            "server/server_main.cc");
  // Folders named like the repository's own inside the path do not confuse it.
  EXPECT_EQ(RepositoryRelative("/home/u/tools/tdbn/tests/server/x.cc", "/home/u/tools/tdbn"),
            "tests/server/x.cc");
  // Not under it (a prefix of a longer name is not a parent): the path, less its leading '/'.
  EXPECT_EQ(RepositoryRelative("/work/main2/server/x.cc", "/work/main"), "work/main2/server/x.cc");
  EXPECT_EQ(RepositoryRelative("/usr/include/absl/flags/parse.cc", "/work/main"),
            "usr/include/absl/flags/parse.cc");
  EXPECT_EQ(RepositoryRelative("client/tdbn_load_main.cc", ""), "client/tdbn_load_main.cc");
}

TEST(UsageTest, DashedFlagNamesAreUnderscoredUpToTheEndOfFlags) {
  EXPECT_EQ(
      UnderscoreFlagNames({"tdbn-load", "--switch-every", "2s", "--sessions-per-stream=4", "--json",
                           "-x-y", "a-b", "--", "--not-a-flag"}),
      std::vector<std::string>({"tdbn-load", "--switch_every", "2s", "--sessions_per_stream=4",
                                "--json", "-x-y", "a-b", "--", "--not-a-flag"}));
  // A value after '=' keeps its dashes; argv[0] is never touched.
  EXPECT_EQ(UnderscoreFlagNames({"--my-prog", "--server=my-host:1"}),
            std::vector<std::string>({"--my-prog", "--server=my-host:1"}));
}

TEST(UsageTest, HelpRequestsAreFoundBeforeTheEndOfFlags) {
  using Kind = HelpRequest::Kind;
  EXPECT_EQ(FindHelpRequest({"p", "--models", "m"}).kind, Kind::kNone);
  EXPECT_EQ(FindHelpRequest({"--help"}).kind, Kind::kNone);  // argv[0]
  EXPECT_EQ(FindHelpRequest({"p", "--", "--help"}).kind, Kind::kNone);
  EXPECT_EQ(FindHelpRequest({"p", "--helpon=x"}).kind, Kind::kNone);  // left to abseil
  EXPECT_EQ(FindHelpRequest({"p", "stream", "--help"}).kind, Kind::kOwn);
  EXPECT_EQ(FindHelpRequest({"p", "-help"}).kind, Kind::kOwn);
  EXPECT_EQ(FindHelpRequest({"p", "--helpshort"}).kind, Kind::kOwn);
  EXPECT_EQ(FindHelpRequest({"p", "--helpfull"}).kind, Kind::kAll);
  const HelpRequest match = FindHelpRequest({"p", "--help=tls"});
  EXPECT_EQ(match.kind, Kind::kAll);
  EXPECT_EQ(match.match, "tls");
}

struct Program {
  std::string path;                // under the build tree
  std::vector<std::string> flags;  // some of its own flags, which --help must list
};

// The real binaries: before the usage config, --help printed "No flags matched." for every one.
TEST(UsageTest, HelpListsEachProgramsOwnFlags) {
  const std::vector<Program> programs = {
      {"server/tdbn-server", {"--models", "--listen", "--auth_token", "--idle_ttl"}},
      {"client/tdbn-client", {"--server", "--token", "--model", "--control"}},
      {"client/tdbn-load", {"--server", "--sessions", "--pacing"}},
      {"tools/train/tdbn-train", {"--recipe", "--out"}},
      {"tools/experiments/tdbn-experiments", {"--model", "--quick", "--seed"}},
      {"tools/convert/tdbn-convert", {"--asf", "--amc"}},
      {"tools/render/tdbn-render", {"--bvh", "--out"}},
  };
  const std::filesystem::path out = std::filesystem::path(::testing::TempDir()) / "cli_usage";
  std::filesystem::create_directories(out);
  int found = 0;
  for (const Program& program : programs) {
    const std::string binary = testing::BinaryDir() + "/" + program.path;
    if (!std::filesystem::exists(binary)) continue;  // not built in this configuration
    ++found;
    testing::Subprocess help({binary, "--help"}, out);
    // Help asked for is not an error (abseil's own --help exits 1).
    EXPECT_EQ(help.Wait(std::chrono::seconds(20)), 0) << program.path << ": " << help.Stderr();
    const std::string text = help.Stdout();
    EXPECT_THAT(text, Not(HasSubstr("No flags matched"))) << program.path;
    for (const std::string& flag : program.flags) {
      EXPECT_THAT(text, HasSubstr(flag + " (")) << program.path << " --help:\n" << text;
    }
    EXPECT_THAT(text, Not(HasSubstr("absl/flags"))) << program.path;
    EXPECT_THAT(text, HasSubstr("Flags from " + program.path.substr(0, program.path.find('/'))))
        << program.path << " --help:\n"
        << text;
  }
  EXPECT_GE(found, 1) << "no program found under " << testing::BinaryDir();
}

// --help=SUBSTRING keeps only the flags that mention it, and a dashed spelling of a flag sets it
// (the unknown-flag error would exit 1 before the usage check's exit 2).
TEST(UsageTest, HelpMatchesASubstringAndDashedFlagsParse) {
  const std::string server = testing::BinaryDir() + "/server/tdbn-server";
  const std::string load = testing::BinaryDir() + "/client/tdbn-load";
  if (!std::filesystem::exists(server) || !std::filesystem::exists(load)) {
    GTEST_SKIP() << "the programs are not built in this configuration";
  }
  const std::filesystem::path out = std::filesystem::path(::testing::TempDir()) / "cli_match";
  std::filesystem::create_directories(out);
  testing::Subprocess help({server, "--help=tls_"}, out);
  EXPECT_EQ(help.Wait(std::chrono::seconds(20)), 0) << help.Stderr();
  EXPECT_THAT(help.Stdout(), HasSubstr("--tls_cert ("));
  EXPECT_THAT(help.Stdout(), HasSubstr("--tls_reload_interval ("));
  EXPECT_THAT(help.Stdout(), Not(HasSubstr("--models (")));

  testing::Subprocess dashed({load, "--sessions-per-stream", "4", "--switch-every=-1s"}, out);
  EXPECT_EQ(dashed.Wait(std::chrono::seconds(20)), 2) << dashed.Stderr();
  EXPECT_THAT(dashed.Stderr(), HasSubstr("--switch_every must be >= 0"));
}

struct Mistake {
  std::vector<std::string> argv;  // argv[0] is the program's path under the build tree
  std::string message;            // part of what it must say
};

// Nonsense the programs used to run with anyway: --connections clamped into [1, 64], a negative
// --switch_every that never switched, a NaN half-life taken for "the default", a port that
// wrapped round (99999 became 34463), positional arguments ignored, --segments out of order.
// Each is now a usage error, exit 2, said before connecting or reading anything.
TEST(UsageTest, NonsenseFlagsAreUsageErrors) {
  const std::vector<Mistake> mistakes = {
      {{"client/tdbn-load", "--connections", "-3"}, "--connections in [1, 64], not -3"},
      {{"client/tdbn-load", "--connections", "1000"}, "--connections in [1, 64], not 1000"},
      {{"client/tdbn-load", "--switch_every=-1s"}, "--switch_every must be >= 0"},
      {{"client/tdbn-load", "--server", "127.0.0.1:99999"}, "port '99999' is not a number"},
      {{"client/tdbn-client", "stream", "--transition_halflife", "nan"},
       "--transition_halflife must be a number"},
      {{"client/tdbn-client", "health", "--server", "127.0.0.1:99999"},
       "--server 127.0.0.1:99999: port '99999' is not a number in [1, 65535]"},
      {{"client/tdbn-client", "models", "--server", "localhost:0"}, "port '0'"},
      {{"client/tdbn-client", "models", "--server", "localhost:"}, "port ''"},
      {{"client/tdbn-client", "models", "--server", "[::1]:70000"}, "port '70000'"},
      {{"client/tdbn-client", "models", "--server", "[::1"}, "--server [::1: no ']' after '['"},
      {{"client/tdbn-client", "models", "--server", "dns:///localhost:123456"}, "port '123456'"},
      {{"tools/render/tdbn-render", "--bvh", "x.bvh", "--out", "x.png", "extra"},
       "unexpected argument 'extra'"},
      {{"tools/render/tdbn-render", "--bvh", "x.bvh", "--out", "x.png", "--segments",
        "80:bend,0:walk"},
       "first entry '80:bend' must start at frame 0"},
      {{"tools/render/tdbn-render", "--bvh", "x.bvh", "--out", "x.png", "--segments",
        "0:walk,80:bend,40:run"},
       "entry '40:run' must start after frame 80"},
      {{"tools/render/tdbn-render", "--bvh", "x.bvh", "--out", "x.png", "--segments",
        "0:walk,0:run"},
       "entry '0:run' must start after frame 0"},
  };
  const std::filesystem::path out = std::filesystem::path(::testing::TempDir()) / "cli_mistakes";
  std::filesystem::create_directories(out);
  int found = 0;
  for (Mistake mistake : mistakes) {
    const std::string shown = mistake.argv[0];
    mistake.argv[0] = testing::BinaryDir() + "/" + mistake.argv[0];
    if (!std::filesystem::exists(mistake.argv[0])) continue;  // not built in this configuration
    ++found;
    testing::Subprocess run(mistake.argv, out);
    EXPECT_EQ(run.Wait(std::chrono::seconds(20)), 2) << shown << ": " << run.Stderr();
    EXPECT_THAT(run.Stderr(), HasSubstr(mistake.message)) << shown;
  }
  EXPECT_GE(found, 1) << "no program found under " << testing::BinaryDir();
}

}  // namespace
}  // namespace tdbn::cli
