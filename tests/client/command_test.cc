#include "client/command.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace tdbn::client {
namespace {

using ::testing::HasSubstr;

Command Parse(const char* line) {
  absl::StatusOr<Command> command = ParseCommand(line);
  EXPECT_TRUE(command.ok()) << line << ": " << command.status();
  return command.ok() ? *command : Command{};
}

TEST(ParseCommandTest, Keywords) {
  EXPECT_EQ(Parse("pause").kind, Command::Kind::kPause);
  EXPECT_EQ(Parse(" RESUME ").kind, Command::Kind::kResume);
  EXPECT_EQ(Parse("quit").kind, Command::Kind::kQuit);
  EXPECT_EQ(Parse("exit").kind, Command::Kind::kQuit);
  EXPECT_EQ(Parse("help").kind, Command::Kind::kHelp);
  EXPECT_EQ(Parse("").kind, Command::Kind::kNone);
  EXPECT_EQ(Parse("   # a comment").kind, Command::Kind::kNone);
}

TEST(ParseCommandTest, Controls) {
  Command run = Parse("run");
  EXPECT_EQ(run.kind, Command::Kind::kControl);
  EXPECT_EQ(run.control, ControlSpec::Named("run"));
  EXPECT_EQ(Parse("bend").control, ControlSpec::Named("bend"));
  EXPECT_EQ(Parse("gait 0.4").control, ControlSpec::Gait(0.4f));
  EXPECT_EQ(Parse("gait=0.4").control, ControlSpec::Gait(0.4f));
  EXPECT_EQ(Parse("mix walk=0.7,run=0.3").control,
            ControlSpec::Mix({{"walk", 0.7f}, {"run", 0.3f}}));
  EXPECT_EQ(Parse("mix walk=0.7, run=0.3").control,
            ControlSpec::Mix({{"walk", 0.7f}, {"run", 0.3f}}));
  EXPECT_EQ(Parse("walk=1,run=0").control, ControlSpec::Mix({{"walk", 1.0f}, {"run", 0.0f}}));
}

TEST(ParseCommandTest, Perturb) {
  Command p = Parse("perturb left_leg");
  EXPECT_EQ(p.kind, Command::Kind::kPerturb);
  EXPECT_EQ(p.part, "left_leg");
  EXPECT_EQ(p.delay_frames, std::nullopt);
  EXPECT_EQ(p.duration_frames, std::nullopt);
  Command q = Parse("perturb Right_Arm 22 40");
  EXPECT_EQ(q.part, "right_arm");
  EXPECT_EQ(q.delay_frames, 22);
  EXPECT_EQ(q.duration_frames, 40);
}

// Outside what the server takes ([1, 10000] and [1, 100000]) the perturbation ended the stream;
// 0 was taken for "not given" and became the default delay and duration.
TEST(ParseCommandTest, PerturbRangesAreTheServers) {
  Command edges = Parse("perturb trunk 10000 100000");
  EXPECT_EQ(edges.delay_frames, 10000);
  EXPECT_EQ(edges.duration_frames, 100000);
  EXPECT_EQ(Parse("perturb trunk 1 1").delay_frames, 1);
  EXPECT_THAT(ParseCommand("perturb left_leg 0 0").status().message(),
              HasSubstr("bad delay '0': expected frames in [1, 10000]"));
  EXPECT_THAT(ParseCommand("perturb left_leg 10001").status().message(), HasSubstr("delay"));
  EXPECT_THAT(ParseCommand("perturb left_leg 22 0").status().message(),
              HasSubstr("bad duration '0': expected frames in [1, 100000]"));
  EXPECT_THAT(ParseCommand("perturb left_leg 22 100001").status().message(), HasSubstr("duration"));
  EXPECT_THAT(ParseCommand("mix walk=1e30").status().message(), HasSubstr("outside [0, 1]"));
}

TEST(ParseCommandTest, RejectsWithHints) {
  EXPECT_THAT(ParseCommand("perturb").status().message(), HasSubstr("usage"));
  EXPECT_THAT(ParseCommand("perturb left_foot").status().message(), HasSubstr("left_leg"));
  EXPECT_THAT(ParseCommand("perturb left_leg -3").status().message(), HasSubstr("delay"));
  EXPECT_THAT(ParseCommand("gait 3").status().message(), HasSubstr("outside"));
  EXPECT_THAT(ParseCommand("gait").status().message(), HasSubstr("usage: gait"));
  EXPECT_THAT(ParseCommand("gait x").status().message(), HasSubstr("commands:"));
  EXPECT_THAT(ParseCommand("mix").status().message(), HasSubstr("usage"));
  EXPECT_THAT(ParseCommand("mix walk").status().message(), HasSubstr("usage"));
  EXPECT_THAT(ParseCommand("pause now").status().message(), HasSubstr("no arguments"));
  EXPECT_THAT(ParseCommand("go faster").status().message(), HasSubstr("unknown command"));
  EXPECT_FALSE(ParseCommand("run!").ok());
}

}  // namespace
}  // namespace tdbn::client
