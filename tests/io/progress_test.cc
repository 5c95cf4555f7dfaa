#include "tools/train/progress.h"

#include <cstdio>
#include <string>

#include "absl/strings/str_split.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace tdbn::train {
namespace {

using ::testing::HasSubstr;

std::string Drive(bool interactive, int epochs) {
  std::FILE* f = std::tmpfile();
  ProgressPrinter printer(f, interactive);
  for (const char* stage : {"trunk", "crbm"}) {
    for (int e = 1; e <= epochs; ++e) {
      model::TrainingProgress p;
      p.stage = stage;
      p.stage_index = std::string(stage) == "crbm" ? 5 : 0;
      p.num_stages = 6;
      p.epoch = {e, epochs, 1.0f / e};
      printer.Report(p);
    }
  }
  printer.Finish();
  std::string out(std::ftell(f), '\0');
  std::rewind(f);
  EXPECT_EQ(std::fread(out.data(), 1, out.size(), f), out.size());
  std::fclose(f);
  return out;
}

TEST(ProgressTest, PlainLinesEveryTenPercentPerLayer) {
  const std::string out = Drive(false, 100);
  std::vector<std::string> lines = absl::StrSplit(out, '\n', absl::SkipEmpty());
  ASSERT_EQ(lines.size(), 22u) << out;  // epoch 1, then 10, 20, ..., 100, for each of 2 layers
  EXPECT_THAT(lines[0], HasSubstr("layer 1/6 trunk: epoch 1/100 reconstruction error 1.0000"));
  EXPECT_THAT(lines[1], HasSubstr("epoch 10/100 reconstruction error 0.1000"));
  EXPECT_THAT(lines[10], HasSubstr("epoch 100/100"));
  EXPECT_THAT(lines[11], HasSubstr("layer 6/6 crbm: epoch 1/100"));
  EXPECT_EQ(out.find('\r'), std::string::npos);
}

TEST(ProgressTest, TerminalRedrawsOneLinePerLayer) {
  const std::string out = Drive(true, 3);
  EXPECT_NE(out.find('\r'), std::string::npos);
  std::vector<std::string> lines = absl::StrSplit(out, '\n', absl::SkipEmpty());
  ASSERT_EQ(lines.size(), 2u) << out;  // each layer's bar ends with a newline when it completes
  EXPECT_THAT(lines[0], HasSubstr("[1/6 trunk"));
  EXPECT_THAT(lines[0], HasSubstr("epoch    3/3"));
  EXPECT_THAT(lines[0], HasSubstr("########################"));
  EXPECT_THAT(lines[1], HasSubstr("[6/6 crbm"));
}

TEST(ProgressTest, FormatsDurations) {
  EXPECT_EQ(FormatDuration(0), "0:00");
  EXPECT_EQ(FormatDuration(65.4), "1:05");
  EXPECT_EQ(FormatDuration(3723), "1:02:03");
  EXPECT_EQ(FormatDuration(-3), "0:00");
}

}  // namespace
}  // namespace tdbn::train
