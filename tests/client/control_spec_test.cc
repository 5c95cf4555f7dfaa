#include "client/control_spec.h"

#include <cstdint>
#include <limits>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace tdbn::client {
namespace {

using ::testing::HasSubstr;

TEST(ParseControlSpecTest, NamedGaitAndMix) {
  EXPECT_EQ(*ParseControlSpec("walk"), ControlSpec::Named("walk"));
  EXPECT_EQ(*ParseControlSpec("  run \n"), ControlSpec::Named("run"));
  EXPECT_EQ(*ParseControlSpec("gait=0.4"), ControlSpec::Gait(0.4f));
  EXPECT_EQ(*ParseControlSpec("gait 1"), ControlSpec::Gait(1.0f));
  EXPECT_EQ(*ParseControlSpec("walk=0.7,run=0.3"),
            ControlSpec::Mix({{"walk", 0.7f}, {"run", 0.3f}}));
  EXPECT_EQ(*ParseControlSpec("walk=0.7+run=0.3"),
            ControlSpec::Mix({{"walk", 0.7f}, {"run", 0.3f}}));
}

TEST(ParseControlSpecTest, ToStringRoundTrips) {
  for (const char* text : {"walk", "gait=0.25", "walk=0.7+run=0.3", "bend=1"}) {
    absl::StatusOr<ControlSpec> spec = ParseControlSpec(text);
    ASSERT_TRUE(spec.ok()) << text << ": " << spec.status();
    EXPECT_EQ(spec->ToString(), text);
    EXPECT_EQ(*ParseControlSpec(spec->ToString()), *spec);
  }
  // Exactly, whatever the digits: six significant ones ("%g") turned 0.1234567 into 0.123457, and
  // a huge or tiny weight into an exponent ("8.9e+15") whose '+' split the mix on reading.
  for (const char* text : {"gait=0.1234567", "walk=0.33333334+run=0.0000001", "gait=1",
                           "walk=0.5+bend=0.0000000001"}) {
    absl::StatusOr<ControlSpec> spec = ParseControlSpec(text);
    ASSERT_TRUE(spec.ok()) << text << ": " << spec.status();
    EXPECT_EQ(spec->ToString(), text);
    EXPECT_EQ(*ParseControlSpec(spec->ToString()), *spec) << spec->ToString();
  }
}

TEST(ParseControlSpecTest, RejectsBadInput) {
  for (const char* text : {"", "   ", "gait=1.5", "gait=-0.1", "gait=abc", "gait=nan", "walk=-1",
                           "walk=0.5,walk=0.5", "=0.3", "walk=", "wa lk", "run!",
                           // 'gait' in a mix would read back as the gait parameter.
                           "run=0.5+gait=0.5", "gait\r=0.5", "Gait\t=1"}) {
    absl::StatusOr<ControlSpec> spec = ParseControlSpec(text);
    EXPECT_EQ(spec.status().code(), absl::StatusCode::kInvalidArgument) << "'" << text << "'";
  }
  EXPECT_THAT(ParseControlSpec("gait=2").status().message(), HasSubstr("outside [0, 1]"));
}

// The server refuses a weight above 1 and ends the stream on it: `mix walk=2` typed into an
// interactive stream ended it with INVALID_ARGUMENT.
TEST(ParseControlSpecTest, RejectsWeightsTheServerRefuses) {
  for (const char* text : {"walk=2", "walk=1e30", "walk=0.5+run=1.0001", "walk=1.5,run=0"}) {
    absl::StatusOr<ControlSpec> spec = ParseControlSpec(text);
    EXPECT_EQ(spec.status().code(), absl::StatusCode::kInvalidArgument) << "'" << text << "'";
    EXPECT_THAT(spec.status().message(), HasSubstr("outside [0, 1]")) << text;
  }
  EXPECT_TRUE(ParseControlSpec("walk=1+run=0").ok());
  EXPECT_THAT(ParseControlSchedule("0s:walk,1s:walk=2").status().message(), HasSubstr("entry 2"));
}

TEST(ParseSecondsTest, Units) {
  EXPECT_DOUBLE_EQ(*ParseSeconds("4s"), 4.0);
  EXPECT_DOUBLE_EQ(*ParseSeconds("250ms"), 0.25);
  EXPECT_DOUBLE_EQ(*ParseSeconds("1.5"), 1.5);
  EXPECT_DOUBLE_EQ(*ParseSeconds("2m"), 120.0);
  for (const char* text : {"", "s", "-1s", "4x", "inf", "abc"}) {
    EXPECT_FALSE(ParseSeconds(text).ok()) << text;
  }
}

TEST(ParseControlScheduleTest, TheIssueExample) {
  absl::StatusOr<std::vector<ScheduledControl>> schedule =
      ParseControlSchedule("0s:walk,4s:run,8s:bend");
  ASSERT_TRUE(schedule.ok()) << schedule.status();
  ASSERT_EQ(schedule->size(), 3u);
  EXPECT_EQ((*schedule)[0], (ScheduledControl{0.0, ControlSpec::Named("walk")}));
  EXPECT_EQ((*schedule)[1], (ScheduledControl{4.0, ControlSpec::Named("run")}));
  EXPECT_EQ((*schedule)[2], (ScheduledControl{8.0, ControlSpec::Named("bend")}));
}

TEST(ParseControlScheduleTest, GaitAndMixEntries) {
  absl::StatusOr<std::vector<ScheduledControl>> schedule =
      ParseControlSchedule("0:walk, 500ms:gait=0.5 ,1.5s:walk=0.5+run=0.5");
  ASSERT_TRUE(schedule.ok()) << schedule.status();
  ASSERT_EQ(schedule->size(), 3u);
  EXPECT_DOUBLE_EQ((*schedule)[1].at_seconds, 0.5);
  EXPECT_EQ((*schedule)[1].control, ControlSpec::Gait(0.5f));
  EXPECT_EQ((*schedule)[2].control, ControlSpec::Mix({{"walk", 0.5f}, {"run", 0.5f}}));
  EXPECT_TRUE(ParseControlSchedule("").ok());
  EXPECT_TRUE(ParseControlSchedule("")->empty());
}

// `--control run` streams a run: a text without any time is one control from the start.
TEST(ParseControlScheduleTest, AControlWithoutATimeAppliesFromTheStart) {
  EXPECT_THAT(*ParseControlSchedule("run"),
              ::testing::ElementsAre(ScheduledControl{0.0, ControlSpec::Named("run")}));
  EXPECT_THAT(*ParseControlSchedule(" gait=0.4 "),
              ::testing::ElementsAre(ScheduledControl{0.0, ControlSpec::Gait(0.4f)}));
  // Outside a timed schedule ',' separates a mix's terms, as ParseControlSpec takes them.
  EXPECT_THAT(*ParseControlSchedule("walk=0.5,run=0.5"),
              ::testing::ElementsAre(
                  ScheduledControl{0.0, ControlSpec::Mix({{"walk", 0.5f}, {"run", 0.5f}})}));
  const absl::Status bad = ParseControlSchedule("walk run").status();
  EXPECT_EQ(bad.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bad.message(), HasSubstr("TIME:CONTROL"));
}

TEST(ParseControlScheduleTest, RejectsBadSchedulesWithPosition) {
  EXPECT_THAT(ParseControlSchedule("0s:walk,4s:run,2s:bend").status().message(),
              HasSubstr("entry 3"));
  EXPECT_THAT(ParseControlSchedule("0s:walk,4s:run,4s:bend").status().message(),
              HasSubstr("does not increase"));
  EXPECT_THAT(ParseControlSchedule("0s:walk,run").status().message(), HasSubstr("TIME:CONTROL"));
  EXPECT_THAT(ParseControlSchedule("xs:walk").status().message(), HasSubstr("entry 1"));
  EXPECT_THAT(ParseControlSchedule("0s:").status().message(), HasSubstr("empty control"));
  EXPECT_FALSE(ParseControlSchedule("0s:walk,,4s:run").ok());
  EXPECT_FALSE(ParseControlSchedule("-1s:walk").ok());
}

TEST(ScheduleFramesTest, FramesFromTheFirstFrame) {
  std::vector<ScheduledControl> schedule = *ParseControlSchedule("0s:walk,4s:run,8.5s:bend");
  EXPECT_THAT(*ScheduleFrames(schedule, 40, 0), ::testing::ElementsAre(0, 160, 340));
  EXPECT_THAT(*ScheduleFrames(schedule, 40, 1000), ::testing::ElementsAre(1000, 1160, 1340));
  EXPECT_TRUE(ScheduleFrames({}, 40, 0)->empty());
}

// Two entries on one frame: the server applied the later, and the first never showed.
TEST(ScheduleFramesTest, RefusesEntriesOnTheSameFrameNamingThem) {
  absl::StatusOr<std::vector<int64_t>> frames =
      ScheduleFrames(*ParseControlSchedule("0s:walk,10ms:run"), 40, 0);
  EXPECT_EQ(frames.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(frames.status().message(), HasSubstr("entries 1 (0s) and 2 (0.01s)"));
  EXPECT_THAT(frames.status().message(), HasSubstr("frame 0"));
  EXPECT_THAT(
      ScheduleFrames(*ParseControlSchedule("0s:walk,1s:run,1010ms:bend"), 40, 0).status().message(),
      HasSubstr("entries 2 (1s) and 3 (1.01s) both land on frame 40"));
  EXPECT_TRUE(ScheduleFrames(*ParseControlSchedule("0s:walk,25ms:run"), 40, 0).ok());
}

// llround(1e300 * 40) is INT64_MIN: the request said "at_frame: must be >= 0, got -9223...".
TEST(ScheduleFramesTest, RefusesFramesThatDoNotFit) {
  EXPECT_THAT(ScheduleFrames(*ParseControlSchedule("0s:walk,1e300s:run"), 40, 0).status().message(),
              HasSubstr("entry 2 (1e+300s): its frame does not fit"));
  EXPECT_FALSE(ScheduleFrames(*ParseControlSchedule("1e17s:run"), 40, 0).ok());
  EXPECT_FALSE(
      ScheduleFrames(*ParseControlSchedule("1s:run"), 40, std::numeric_limits<int64_t>::max() - 10)
          .ok());
}

TEST(ControlAtTest, PicksTheEntryInForce) {
  std::vector<ScheduledControl> schedule = *ParseControlSchedule("1s:walk,4s:run,8s:bend");
  EXPECT_EQ(ControlAt(schedule, 0.5), nullptr);
  EXPECT_EQ(ControlAt(schedule, 1.0)->control.name, "walk");
  EXPECT_EQ(ControlAt(schedule, 3.999)->control.name, "walk");
  EXPECT_EQ(ControlAt(schedule, 4.0)->control.name, "run");
  EXPECT_EQ(ControlAt(schedule, 100)->control.name, "bend");
  EXPECT_EQ(ControlAt({}, 1.0), nullptr);
}

TEST(CheckControlNamesTest, AcceptsWhatTheModelHasNamesWhatItLacks) {
  const std::vector<std::string> controls = {"walk", "run", "bend"};
  EXPECT_TRUE(CheckControlNames(ControlSpec::Named("run"), controls).ok());
  EXPECT_TRUE(CheckControlNames(ControlSpec::Gait(0.4f), controls).ok());
  EXPECT_TRUE(CheckControlNames(*ParseControlSpec("walk=0.5,bend=0.5"), controls).ok());

  const absl::Status typo = CheckControlNames(ControlSpec::Named("rnu"), controls);
  EXPECT_EQ(typo.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(typo.message(), HasSubstr("unknown control 'rnu'; the model has: walk, run, bend"));
  EXPECT_THAT(CheckControlNames(*ParseControlSpec("walk=0.5,jump=0.5"), controls).message(),
              HasSubstr("'jump'"));
  // A gait parameter mixes the first two controls: a one-control model has no gait.
  EXPECT_THAT(CheckControlNames(ControlSpec::Gait(0.5f), {"walk"}).message(),
              HasSubstr("the model has: walk"));
  EXPECT_FALSE(CheckControlNames(ControlSpec::Named("walk"), {}).ok());
}

}  // namespace
}  // namespace tdbn::client
