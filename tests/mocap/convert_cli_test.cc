// Runs the tdbn-convert binary: good conversions produce files that read back, bad input exits
// non-zero with a "file:line:" message and leaves no output file.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/mocap/amc.h"
#include "core/mocap/asf.h"
#include "core/mocap/bvh.h"
#include "core/util/file.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace tdbn::mocap {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class ConvertCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/tdbn_convert_XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Exit code of the binary; its stderr is left in stderr_.
  int Convert(const std::string& args) {
    const std::string err = dir_ + "/stderr.txt";
    const int rc = std::system(absl::StrCat(TDBN_CONVERT_BINARY, " ", args, " 2>", err).c_str());
    absl::StatusOr<std::string> text = util::ReadFile(err);
    stderr_ = text.ok() ? *text : "";
    fs::remove(err);
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }

  std::string dir_;
  std::string stderr_;
};

constexpr char kInput[] = "--asf data/cmu/35.asf --amc data/cmu/35_01.amc";

TEST_F(ConvertCliTest, BvhAt40Fps) {
  ASSERT_EQ(Convert(absl::StrCat(kInput, " --out ", Path("w.bvh"), " --fps 40")), 0) << stderr_;
  absl::StatusOr<BvhClip> clip = ReadBvhFile(Path("w.bvh"));
  ASSERT_TRUE(clip.ok()) << clip.status();
  EXPECT_EQ(clip->frames.rows(), 120);  // ceil(358 / 3)
  EXPECT_NEAR(clip->frame_time, 0.025, 1e-9);
  EXPECT_EQ(clip->joints.size(), 31u);
}

TEST_F(ConvertCliTest, FpsZeroIsTheCaptureRate) {
  ASSERT_EQ(Convert(absl::StrCat(kInput, " --out ", Path("w.bvh"), " --fps 0")), 0) << stderr_;
  absl::StatusOr<BvhClip> clip = ReadBvhFile(Path("w.bvh"));
  ASSERT_TRUE(clip.ok()) << clip.status();
  EXPECT_EQ(clip->frames.rows(), 358);
  EXPECT_NEAR(clip->frame_time, 1.0 / 120, 1e-9);
}

TEST_F(ConvertCliTest, CsvHasNamedColumnsFrameAndTime) {
  ASSERT_EQ(Convert(absl::StrCat(kInput, " --out ", Path("w.csv"), " --fps 40")), 0) << stderr_;
  absl::StatusOr<std::string> text = util::ReadFile(Path("w.csv"));
  ASSERT_TRUE(text.ok());
  std::vector<std::string> lines = absl::StrSplit(*text, '\n', absl::SkipEmpty());
  ASSERT_EQ(lines.size(), 121u);
  std::vector<std::string> header = absl::StrSplit(lines[0], ',');
  ASSERT_EQ(header.size(), 61u);
  EXPECT_EQ(header[0], "frame");
  EXPECT_EQ(header[1], "time");
  EXPECT_EQ(header[2], "root.rx");
  std::vector<std::string> row = absl::StrSplit(lines[2], ',');
  EXPECT_EQ(row.size(), 61u);
  EXPECT_EQ(row[0], "1");
  EXPECT_EQ(row[1], "0.025000");
}

TEST_F(ConvertCliTest, AmcRangeRewrite) {
  ASSERT_EQ(Convert(absl::StrCat(kInput, " --out ", Path("cut.amc"), " --frames 11:110")), 0)
      << stderr_;
  absl::StatusOr<Skeleton> s = ReadAsfFile("data/cmu/35.asf");
  ASSERT_TRUE(s.ok());
  absl::StatusOr<Motion> cut = ReadAmcFile(Path("cut.amc"), *s);
  absl::StatusOr<Motion> full = ReadAmcFile("data/cmu/35_01.amc", *s);
  ASSERT_TRUE(cut.ok() && full.ok()) << cut.status();
  ASSERT_EQ(cut->num_frames(), 100);
  EXPECT_LT((cut->frames - full->frames.middleRows(10, 100)).cwiseAbs().maxCoeff(), 1e-6);
}

TEST_F(ConvertCliTest, BadInputFailsWithoutOutput) {
  // A corrupt value on line 5 of a copy of the clip.
  absl::StatusOr<std::string> amc = util::ReadFile("data/cmu/35_01.amc");
  ASSERT_TRUE(amc.ok());
  std::string broken = *amc;
  broken.replace(broken.find("4.40047"), 7, "4.4x047");
  ASSERT_TRUE(util::WriteFileAtomically(Path("bad.amc"), broken).ok());
  const std::string out = Path("out.bvh");
  EXPECT_NE(Convert(absl::StrCat("--asf data/cmu/35.asf --amc ", Path("bad.amc"), " --out ", out)),
            0);
  EXPECT_THAT(stderr_, HasSubstr("bad.amc:5: bad value '4.4x047'"));
  EXPECT_EQ(std::count(stderr_.begin(), stderr_.end(), '\n'), 1);
  EXPECT_FALSE(fs::exists(out));

  EXPECT_NE(Convert(absl::StrCat(kInput, " --out ", out, " --fps 50")), 0);
  EXPECT_THAT(stderr_, HasSubstr("whole number"));
  for (const char* rate : {"-40", "nan", "inf"}) {
    EXPECT_NE(Convert(absl::StrCat(kInput, " --out ", out, " --fps ", rate)), 0) << rate;
    EXPECT_THAT(stderr_, HasSubstr("--fps must be a positive number, or 0 for the capture rate"))
        << rate;
  }
  for (const char* rate : {"0", "inf", "-120", "nan"}) {
    EXPECT_NE(Convert(absl::StrCat(kInput, " --out ", out, " --capture_fps ", rate)), 0) << rate;
    EXPECT_THAT(stderr_, HasSubstr("--capture_fps must be a positive number")) << rate;
  }
  EXPECT_NE(Convert(absl::StrCat(kInput, " --out ", out, " --frames 0:5")), 0);
  EXPECT_NE(Convert(absl::StrCat(kInput, " --out ", out, " --frames 300:400")), 0);
  EXPECT_THAT(stderr_, HasSubstr("beyond its 358 frames"));
  EXPECT_NE(Convert(absl::StrCat(kInput, " --out ", Path("out.txt"))), 0);
  EXPECT_NE(Convert(absl::StrCat("--asf data/cmu/nope.asf --amc data/cmu/35_01.amc --out ", out)),
            0);
  EXPECT_NE(Convert("--out " + out), 0);
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(Path("out.txt")));
  // Only the input copy is left in the directory: no temporaries either.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 1);
}

// Values beyond what ParseBvh reads (1e7) are an error, not a file our own reader refuses.
TEST_F(ConvertCliTest, BvhBeyondWhatReadsBackFailsWithoutOutput) {
  absl::StatusOr<std::string> amc = util::ReadFile("data/cmu/35_01.amc");
  ASSERT_TRUE(amc.ok());
  std::string far = *amc;
  far.replace(far.find("4.40047"), 7, "2000000");  // root tx of frame 1
  ASSERT_TRUE(util::WriteFileAtomically(Path("far.amc"), far).ok());
  const std::string input = absl::StrCat("--asf data/cmu/35.asf --amc ", Path("far.amc"));
  ASSERT_EQ(Convert(absl::StrCat(input, " --out ", Path("ok.bvh"))), 0) << stderr_;
  EXPECT_TRUE(ReadBvhFile(Path("ok.bvh")).ok());
  const std::string out = Path("out.bvh");
  EXPECT_NE(Convert(absl::StrCat(input, " --out ", out, " --scale 10")), 0);
  EXPECT_THAT(stderr_, HasSubstr("cannot write BVH: frame 0 joint 'root' Xposition"));
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace tdbn::mocap
