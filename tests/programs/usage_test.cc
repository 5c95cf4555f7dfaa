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
    help.Wait(std::chrono::seconds(20));
    const std::string text = help.Stdout() + help.Stderr();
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

}  // namespace
}  // namespace tdbn::cli
