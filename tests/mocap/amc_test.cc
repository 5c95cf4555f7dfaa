#include "core/mocap/amc.h"

#include <filesystem>
#include <limits>
#include <string>

#include "absl/strings/str_replace.h"
#include "core/mocap/asf.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/mocap/test_util.h"

namespace tdbn::mocap {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using testing::ReadData;

class AmcTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    absl::StatusOr<Skeleton> s35 = ReadAsfFile("data/cmu/35.asf");
    absl::StatusOr<Skeleton> s13 = ReadAsfFile("data/cmu/13.asf");
    ASSERT_TRUE(s35.ok() && s13.ok());
    skel35_ = new Skeleton(*std::move(s35));
    skel13_ = new Skeleton(*std::move(s13));
  }
  static const Skeleton& S35() { return *skel35_; }
  static const Skeleton& S13() { return *skel13_; }
  static Skeleton* skel35_;
  static Skeleton* skel13_;
};
Skeleton* AmcTest::skel35_ = nullptr;
Skeleton* AmcTest::skel13_ = nullptr;

TEST_F(AmcTest, EveryShippedClipParsesAgainstItsSkeleton) {
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator("data/cmu")) {
    const std::string name = entry.path().filename().string();
    if (entry.path().extension() != ".amc") continue;
    ++files;
    const Skeleton& skeleton = name.rfind("13_", 0) == 0 ? S13() : S35();
    absl::StatusOr<Motion> m = ReadAmcFile(entry.path().string(), skeleton);
    ASSERT_TRUE(m.ok()) << name << ": " << m.status();
    EXPECT_EQ(m->frames.cols(), 62) << name;
    EXPECT_GT(m->num_frames(), 100) << name;
    EXPECT_DOUBLE_EQ(m->fps, 120.0);
  }
  EXPECT_EQ(files, 50);  // 33 of subject 35, 2 of 13, 3 of 02, 12 of 16
}

TEST_F(AmcTest, FrameCountsMatchTheReadme) {
  absl::StatusOr<Motion> m = ReadAmcFile("data/cmu/35_01.amc", S35());
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->num_frames(), 358);
  absl::StatusOr<Motion> m13 = ReadAmcFile("data/cmu/13_29.amc", S13());
  ASSERT_TRUE(m13.ok());
  EXPECT_EQ(m13->num_frames(), 4592);
}

TEST_F(AmcTest, ValuesAreStoredInCanonicalOrder) {
  absl::StatusOr<Motion> m = ReadAmcFile("data/cmu/35_01.amc", S35());
  ASSERT_TRUE(m.ok());
  const std::vector<int> off = S35().ChannelOffsets();
  // From the file, frame 1: "root 4.40047 17.8934 -21.0986 -0.943965 -8.37963 -7.42612",
  // "lfemur -27.9936 -4.46438 -9.04925", "rthumb 7.96145 -6.17659", "ltoes 1.09177".
  EXPECT_DOUBLE_EQ(m->frames(0, 0), 4.40047);
  EXPECT_DOUBLE_EQ(m->frames(0, 5), -7.42612);
  EXPECT_DOUBLE_EQ(m->frames(0, off[S35().FindBone("lfemur")] + 2), -9.04925);
  EXPECT_DOUBLE_EQ(m->frames(0, off[S35().FindBone("rthumb")] + 1), -6.17659);
  EXPECT_DOUBLE_EQ(m->frames(0, off[S35().FindBone("ltoes")]), 1.09177);
  // lfemur follows lhipjoint (no dofs) directly after the root.
  EXPECT_EQ(off[S35().FindBone("lfemur")], 6);
}

TEST_F(AmcTest, CrlfAndLfGiveEqualResults) {
  const std::string crlf = ReadData("35_02.amc");
  absl::StatusOr<Motion> a = ParseAmc(crlf, S35(), "a.amc");
  absl::StatusOr<Motion> b = ParseAmc(absl::StrReplaceAll(crlf, {{"\r\n", "\n"}}), S35(), "b.amc");
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->frames, b->frames);
}

TEST_F(AmcTest, FormatRoundTrips) {
  absl::StatusOr<Motion> m = ReadAmcFile("data/cmu/35_03.amc", S35());
  ASSERT_TRUE(m.ok());
  absl::StatusOr<Motion> back = ParseAmc(FormatAmc(S35(), *m), S35(), "rt.amc");
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->frames.rows(), m->frames.rows());
  EXPECT_LT((back->frames - m->frames).cwiseAbs().maxCoeff(), 1e-6);
}

// Two frames of a tiny skeleton: root (6 dofs), a (rx rz), b (rx).
constexpr char kAsf[] =
    ":root\n order TX TY TZ RX RY RZ\n axis XYZ\n position 0 0 0\n orientation 0 0 0\n"
    ":bonedata\n begin\n id 1\n name a\n direction 0 -1 0\n length 2\n axis 0 0 0 XYZ\n"
    " dof rx rz\n end\n begin\n id 2\n name b\n direction 1 0 0\n length 3\n axis 0 0 0 XYZ\n"
    " dof rx\n end\n begin\n id 3\n name c\n direction 1 0 0\n length 1\n axis 0 0 0 XYZ\n end\n"
    ":hierarchy\n begin\n root a\n a b\n b c\n end\n";
constexpr char kAmc[] =
    ":FULLY-SPECIFIED\n"  // 1
    ":DEGREES\n"          // 2
    "1\n"                 // 3
    "root 1 2 3 4 5 6\n"  // 4
    "b 7\n"               // 5
    "a 8 9\n"             // 6
    "2\n"                 // 7
    "root 1 2 3 4 5 6\n"  // 8
    "a 8 9\n"             // 9
    "b 7\n";              // 10

class SmallAmcTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<Skeleton> s = ParseAsf(kAsf, "s.asf");
    ASSERT_TRUE(s.ok()) << s.status();
    skeleton_ = *s;
  }
  absl::Status Edited(const std::string& from, const std::string& to) {
    std::string text = kAmc;
    size_t pos = text.rfind(from);
    EXPECT_NE(pos, std::string::npos) << from;
    text.replace(pos, from.size(), to);
    return ParseAmc(text, skeleton_, "m.amc").status();
  }
  void ExpectError(const absl::Status& s, const std::string& where, const std::string& what) {
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
    EXPECT_THAT(std::string(s.message()), HasSubstr(where)) << s;
    EXPECT_THAT(std::string(s.message()), HasSubstr(what)) << s;
  }
  Skeleton skeleton_;
};

TEST_F(SmallAmcTest, ReordersToCanonical) {
  absl::StatusOr<Motion> m = ParseAmc(kAmc, skeleton_, "m.amc", 60.0);
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->num_frames(), 2);
  EXPECT_DOUBLE_EQ(m->fps, 60.0);
  const double expected[] = {1, 2, 3, 4, 5, 6, 8, 9, 7};
  for (int c = 0; c < 9; ++c) {
    EXPECT_EQ(m->frames(0, c), expected[c]);
    EXPECT_EQ(m->frames(1, c), expected[c]);
  }
}

TEST_F(SmallAmcTest, RadiansBecomeDegreesButTranslationsDoNot) {
  absl::StatusOr<Motion> m =
      ParseAmc(absl::StrReplaceAll(kAmc, {{":DEGREES", ":RADIANS"}}), skeleton_, "m.amc");
  ASSERT_TRUE(m.ok());
  EXPECT_DOUBLE_EQ(m->frames(0, 0), 1.0);
  EXPECT_NEAR(m->frames(0, 3), 4.0 * 180.0 / M_PI, 1e-9);
}

// Found by amc_fuzz: 195803 rad is within the parser's limit but 1.1e7 degrees is not, so the
// motion did not format back into an AMC file that parses.
TEST_F(SmallAmcTest, RadiansBeyondTheLimitInDegreesAreRejected) {
  const std::string radians = absl::StrReplaceAll(kAmc, {{":DEGREES", ":RADIANS"}});
  const std::string big = absl::StrReplaceAll(radians, {{"a 8 9\nb 7\n", "a 8 195803\nb 7\n"}});
  ASSERT_NE(big, radians);
  ExpectError(ParseAmc(big, skeleton_, "m.amc").status(),
              "m.amc:9:", "value '195803' for bone 'a' is beyond 1e+07 in degrees");
  // The same number in degrees, and a large radian value still inside the limit, parse.
  EXPECT_TRUE(
      ParseAmc(absl::StrReplaceAll(big, {{":RADIANS", ":DEGREES"}}), skeleton_, "m.amc").ok());
  EXPECT_TRUE(ParseAmc(absl::StrReplaceAll(radians, {{"a 8 9\nb 7\n", "a 8 174000\nb 7\n"}}),
                       skeleton_, "m.amc")
                  .ok());
}

TEST_F(SmallAmcTest, BrokenInputs) {
  ExpectError(ParseAmc("", skeleton_, "m.amc").status(), "m.amc:1:", "empty file");
  ExpectError(ParseAmc(":FULLY-SPECIFIED\n:DEGREES\n", skeleton_, "m.amc").status(),
              "m.amc:2:", "no frames");
  ExpectError(Edited("b 7\n", "b 7 8\n"), "m.amc:10:", "'b' has 2 values, the skeleton says 1");
  ExpectError(Edited("a 8 9\n", "a 8\n"), "m.amc:9:", "has 1 values");
  ExpectError(Edited("a 8 9\n", "a 8 x9\n"), "m.amc:9:", "bad value 'x9'");
  ExpectError(Edited("a 8 9\n", "a 8 nan\n"), "m.amc:9:", "bad value 'nan'");
  ExpectError(Edited("a 8 9\n", "a 8 inf\n"), "m.amc:9:", "bad value 'inf'");
  ExpectError(Edited("a 8 9\n", "a 8 1e300\n"), "m.amc:9:", "bad value '1e300'");
  ExpectError(Edited("a 8 9\n", "zz 8 9\n"), "m.amc:9:", "unknown bone 'zz'");
  ExpectError(Edited("a 8 9\n", "c 8\n"), "m.amc:9:", "'c' has no dofs");
  ExpectError(Edited("a 8 9\n", "b 7\n"), "m.amc:10:", "'b' twice in frame 2");
  ExpectError(Edited("2\n", "3\n"), "m.amc:7:", "frame number 3 where 2 was expected");
  ExpectError(Edited("2\n", "2 2\n"), "m.amc:7:", "expected a frame number");
  ExpectError(Edited("1\n", "0\n"), "m.amc:3:", "frame number 0 where 1 was expected");
  ExpectError(Edited("1\n", "99999999999\n"), "m.amc:3:", "expected a frame number");
  ExpectError(Edited(":DEGREES\n", ":DEGREES\nroot 1 2 3 4 5 6\n"),
              "m.amc:3:", "before the first frame");
  ExpectError(Edited(":DEGREES\n", ":WEIRD\n"), "m.amc:2:", "unknown header keyword");
  // Truncated: the last frame lacks bone b.
  ExpectError(Edited("b 7\n", ""), "m.amc:9:", "frame 2 (line 7) is missing bone 'b'");
  // Missing bone in the middle frame.
  ExpectError(Edited("a 8 9\n2\n", "2\n"), "m.amc:6:", "frame 1 (line 3) is missing bone 'a'");
  ExpectError(ParseAmc("1\nroot " + std::string(2 << 20, '1') + "\n", skeleton_, "m.amc").status(),
              "m.amc:2:", "longer than");
}

TEST_F(SmallAmcTest, InlineCommentsAreSkipped) {
  const std::string text = absl::StrReplaceAll(
      kAmc, {{":DEGREES\n", ":DEGREES # angles\n"}, {"a 8 9\n2\n", "a 8 9# last of 1\n2  #\n"}});
  ASSERT_NE(text.find("9# last"), std::string::npos);
  absl::StatusOr<Motion> m = ParseAmc(text, skeleton_, "m.amc");
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->num_frames(), 2);
  EXPECT_EQ(m->frames(0, 7), 9);
}

// The capture rate is an argument, not something in the file, so its error has no file:line.
TEST_F(SmallAmcTest, BadFrameRateNamesTheRateNotALine) {
  for (double fps : {0.0, -40.0, std::numeric_limits<double>::infinity(),
                     std::numeric_limits<double>::quiet_NaN()}) {
    const absl::Status s = ParseAmc(kAmc, skeleton_, "m.amc", fps).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
    EXPECT_THAT(std::string(s.message()), HasSubstr("capture frame rate for m.amc")) << s;
    EXPECT_THAT(std::string(s.message()), Not(HasSubstr("m.amc:"))) << s;
  }
}

TEST_F(AmcTest, RealClipCutAnywhereFailsOrIsAPrefix) {
  const std::string text = ReadData("35_01.amc");
  for (size_t cut = 1; cut < text.size(); cut += 9973) {
    absl::StatusOr<Motion> m = ParseAmc(text.substr(0, cut), S35(), "cut.amc");
    if (m.ok()) {
      // Only a cut within the last line of a frame parses (that line's last number may be cut
      // short), and then the frames before it are a prefix of the clip.
      absl::StatusOr<Motion> full = ParseAmc(text, S35(), "full.amc");
      ASSERT_TRUE(full.ok());
      const int n = m->num_frames() - 1;
      EXPECT_EQ(m->frames.topRows(n), full->frames.topRows(n));
    } else {
      EXPECT_THAT(std::string(m.status().message()), HasSubstr("cut.amc:"));
    }
  }
}

}  // namespace
}  // namespace tdbn::mocap

namespace tdbn::mocap {
namespace {

// Random byte edits of real files: the parsers must return (a value or INVALID_ARGUMENT with
// "file:line:"), never crash or hang.
TEST(MutationTest, RandomEditsNeverCrash) {
  const std::string asf = ReadData("35.asf");
  const std::string amc = ReadData("35_01.amc").substr(0, 20000);
  absl::StatusOr<Skeleton> skeleton = ParseAsf(asf, "35.asf");
  ASSERT_TRUE(skeleton.ok());
  uint32_t seed = 12345;
  auto next = [&seed]() {
    seed = seed * 1664525u + 1013904223u;
    return seed >> 8;
  };
  const char alphabet[] = "0123456789 -.:e\n\r(abcxyz#";
  int asf_errors = 0, amc_errors = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::string a = asf, m = amc;
    for (int k = 0; k < 1 + static_cast<int>(next() % 4); ++k) {
      a[next() % a.size()] = alphabet[next() % (sizeof(alphabet) - 1)];
      m[next() % m.size()] = alphabet[next() % (sizeof(alphabet) - 1)];
    }
    absl::StatusOr<Skeleton> s = ParseAsf(a, "m.asf");
    if (!s.ok()) {
      ++asf_errors;
      EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
      EXPECT_EQ(std::string(s.status().message()).rfind("m.asf:", 0), 0u) << s.status();
    }
    absl::StatusOr<Motion> motion = ParseAmc(m, *skeleton, "m.amc");
    if (!motion.ok()) {
      ++amc_errors;
      EXPECT_EQ(std::string(motion.status().message()).rfind("m.amc:", 0), 0u) << motion.status();
    }
  }
  // Most edits hit numbers or names and are caught.
  EXPECT_GT(asf_errors, 30);
  EXPECT_GT(amc_errors, 30);
}

}  // namespace
}  // namespace tdbn::mocap
