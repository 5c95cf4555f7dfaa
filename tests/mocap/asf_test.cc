#include "core/mocap/asf.h"

#include <string>

#include "absl/strings/str_replace.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/mocap/test_util.h"

namespace tdbn::mocap {
namespace {

using ::testing::HasSubstr;
using testing::ReadData;

std::string ToLf(const std::string& s) { return absl::StrReplaceAll(s, {{"\r\n", "\n"}}); }

TEST(AsfTest, ParsesSubject35) {
  absl::StatusOr<Skeleton> s = ReadAsfFile("data/cmu/35.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->bones.size(), 31u);
  EXPECT_EQ(s->NumChannels(), 62);
  EXPECT_DOUBLE_EQ(s->length_unit, 0.45);
  EXPECT_TRUE(s->degrees);
  const Bone& root = s->bones[0];
  EXPECT_EQ(root.name, "root");
  ASSERT_EQ(root.dofs.size(), 6u);
  EXPECT_EQ(root.dofs[0], Dof::kTx);
  EXPECT_EQ(root.dofs[5], Dof::kRz);
  // Values read from the file by hand.
  const int femur = s->FindBone("lfemur");
  ASSERT_GE(femur, 0);
  const Bone& f = s->bones[femur];
  EXPECT_EQ(f.id, 2);
  EXPECT_NEAR(f.length, 7.41015, 1e-12);
  EXPECT_NEAR(f.direction.x(), 0.34202, 1e-5);
  EXPECT_NEAR(f.direction.norm(), 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(f.axis_deg.z(), 20.0);
  EXPECT_EQ(f.axis_order, "XYZ");
  ASSERT_EQ(f.dofs.size(), 3u);
  ASSERT_EQ(f.limits.size(), 3u);
  EXPECT_DOUBLE_EQ(f.limits[0].first, -160.0);
  EXPECT_DOUBLE_EQ(f.limits[2].second, 70.0);
  EXPECT_EQ(s->bones[f.parent].name, "lhipjoint");
  EXPECT_EQ(s->bones[s->FindBone("lhipjoint")].parent, 0);
  EXPECT_TRUE(s->bones[s->FindBone("lhipjoint")].dofs.empty());
  // thorax lowerneck lclavicle rclavicle
  const Bone& thorax = s->bones[s->FindBone("thorax")];
  ASSERT_EQ(thorax.children.size(), 3u);
  EXPECT_EQ(s->bones[thorax.children[1]].name, "lclavicle");
  EXPECT_EQ(root.children.size(), 3u);
}

TEST(AsfTest, ChannelsAreInAsfBoneOrder) {
  absl::StatusOr<Skeleton> s = ReadAsfFile("data/cmu/35.asf");
  ASSERT_TRUE(s.ok());
  std::vector<Channel> ch = s->Channels();
  ASSERT_EQ(ch.size(), 62u);
  EXPECT_EQ(ch[0], (Channel{0, Dof::kTx}));
  EXPECT_EQ(s->bones[ch[6].bone].name, "lfemur");  // lhipjoint has no dofs
  std::vector<int> offsets = s->ChannelOffsets();
  for (size_t i = 0; i < ch.size(); ++i) {
    EXPECT_GE(static_cast<int>(i), offsets[ch[i].bone]);
  }
}

TEST(AsfTest, Subject13HasSameTopologyAndLfEndings) {
  absl::StatusOr<Skeleton> a = ReadAsfFile("data/cmu/35.asf");
  absl::StatusOr<Skeleton> b = ReadAsfFile("data/cmu/13.asf");
  ASSERT_TRUE(a.ok() && b.ok()) << b.status();
  ASSERT_EQ(a->bones.size(), b->bones.size());
  for (size_t i = 0; i < a->bones.size(); ++i) {
    EXPECT_EQ(a->bones[i].name, b->bones[i].name);
    EXPECT_EQ(a->bones[i].dofs, b->bones[i].dofs);
    EXPECT_EQ(a->bones[i].parent, b->bones[i].parent);
  }
  EXPECT_NE(a->bones[2].length, b->bones[2].length);
}

TEST(AsfTest, CrlfAndLfGiveEqualResults) {
  const std::string crlf = ReadData("35.asf");
  ASSERT_NE(crlf.find("\r\n"), std::string::npos);
  absl::StatusOr<Skeleton> a = ParseAsf(crlf, "crlf.asf");
  absl::StatusOr<Skeleton> b = ParseAsf(ToLf(crlf), "lf.asf");
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->bones.size(), b->bones.size());
  for (size_t i = 0; i < a->bones.size(); ++i) {
    EXPECT_EQ(a->bones[i].name, b->bones[i].name);
    EXPECT_EQ(a->bones[i].direction, b->bones[i].direction);
    EXPECT_EQ(a->bones[i].length, b->bones[i].length);
    EXPECT_EQ(a->bones[i].axis_deg, b->bones[i].axis_deg);
    EXPECT_EQ(a->bones[i].limits, b->bones[i].limits);
    EXPECT_EQ(a->bones[i].children, b->bones[i].children);
  }
}

// A minimal valid skeleton; tests break one thing at a time.
constexpr char kSmall[] =
    ":version 1.10\n"              // 1
    ":name T\n"                    // 2
    ":units\n"                     // 3
    "  length 0.45\n"              // 4
    "  angle deg\n"                // 5
    ":root\n"                      // 6
    "  order TX TY TZ RX RY RZ\n"  // 7
    "  axis XYZ\n"                 // 8
    "  position 0 0 0\n"           // 9
    "  orientation 0 0 0\n"        // 10
    ":bonedata\n"                  // 11
    "  begin\n"                    // 12
    "    id 1\n"                   // 13
    "    name a\n"                 // 14
    "    direction 0 -1 0\n"       // 15
    "    length 2\n"               // 16
    "    axis 0 0 0 XYZ\n"         // 17
    "    dof rx rz\n"              // 18
    "    limits (-10 10)\n"        // 19
    "           (-20 20)\n"        // 20
    "  end\n"                      // 21
    "  begin\n"                    // 22
    "    id 2\n"                   // 23
    "    name b\n"                 // 24
    "    direction 1 0 0\n"        // 25
    "    length 3\n"               // 26
    "    axis 0 0 45 XYZ\n"        // 27
    "    dof rx\n"                 // 28
    "    limits (-10 170)\n"       // 29
    "  end\n"                      // 30
    ":hierarchy\n"                 // 31
    "  begin\n"                    // 32
    "    root a\n"                 // 33
    "    a b\n"                    // 34
    "  end\n";                     // 35

absl::Status ParseSmall(const std::string& from, const std::string& to) {
  std::string text = kSmall;
  size_t pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  text.replace(pos, from.size(), to);
  return ParseAsf(text, "t.asf").status();
}

TEST(AsfTest, SmallSkeletonParses) {
  absl::StatusOr<Skeleton> s = ParseAsf(kSmall, "t.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->NumChannels(), 6 + 2 + 1);
  EXPECT_EQ(s->bones[2].parent, 1);
}

void ExpectError(const absl::Status& s, const std::string& where, const std::string& what) {
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr(where)) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr(what)) << s;
}

TEST(AsfTest, BrokenInputsReportFileAndLine) {
  ExpectError(ParseAsf("", "e.asf").status(), "e.asf:1:", "empty file");
  ExpectError(ParseAsf("# only a comment\n\n", "e.asf").status(), "e.asf:", "empty file");
  ExpectError(ParseSmall("    a b\n", "    a zz\n"), "t.asf:34:", "unknown bone 'zz'");
  ExpectError(ParseSmall("    root a\n", "    nobody a\n"), "t.asf:33:", "unknown bone 'nobody'");
  ExpectError(ParseSmall("length 3\n", "length 3x\n"), "t.asf:26:", "bad length");
  ExpectError(ParseSmall("direction 1 0 0", "direction 1 zero 0"), "t.asf:25:", "bad number");
  ExpectError(ParseSmall("direction 1 0 0", "direction 1 nan 0"), "t.asf:25:", "bad number");
  ExpectError(ParseSmall("direction 1 0 0", "direction 1 inf 0"), "t.asf:25:", "bad number");
  ExpectError(ParseSmall("length 3\n", "length 1e300\n"), "t.asf:26:", "bad length");
  ExpectError(ParseSmall("name b\n", "name a\n"), "t.asf:30:", "duplicate bone 'a'");
  ExpectError(ParseSmall("           (-20 20)\n", ""), "t.asf:20:", "2 dofs but 1 limits");
  ExpectError(ParseSmall("    limits (-10 170)\n", "    limits (-10 170) (0 1)\n"),
              "t.asf:29:", "more limits");
  ExpectError(ParseSmall("    a b\n", "    a b\n    b a\n"), "t.asf:35:", "already has parent");
  ExpectError(ParseSmall("    root a\n    a b\n", "    a b\n    b a\n"), "t.asf:", "cycle");
  ExpectError(ParseSmall("    a b\n", "    b root\n"), "t.asf:34:", "cycle");
  ExpectError(ParseSmall(":hierarchy\n  begin\n    root a\n    a b\n  end\n", ""),
              "t.asf:", "missing :hierarchy");
  ExpectError(ParseSmall("    a b\n", ""), "t.asf:", "'b' is not in the hierarchy");
  ExpectError(ParseSmall(":root\n", ":rot\n"), "t.asf:", "missing :root");
  ExpectError(ParseSmall("  order TX TY TZ RX RY RZ\n", "  order TX TY TQ\n"),
              "t.asf:7:", "unknown root dof");
  ExpectError(ParseSmall("axis 0 0 45 XYZ", "axis 0 0 45 XXZ"), "t.asf:27:", "bad axis order");
  ExpectError(ParseSmall("    dof rx\n", "    dof rx rw\n"), "t.asf:28:", "unsupported dof");
  // Truncated in the middle of a bone block, and in the hierarchy.
  const std::string full = kSmall;
  ExpectError(ParseAsf(full.substr(0, full.find("    length 3")), "t.asf").status(),
              "t.asf:25:", "inside the bone block begun at line 22");
  ExpectError(ParseAsf(full.substr(0, full.find("    a b")), "t.asf").status(),
              "t.asf:33:", "inside :hierarchy");
  // A huge line is refused before it is tokenised.
  ExpectError(ParseAsf(":name " + std::string(2 << 20, 'x') + "\n", "t.asf").status(),
              "t.asf:1:", "longer than");
}

// An AMC file could not name these bones (its lines starting '#', ':' or a number are comments,
// header keywords and frame numbers), and a line starting 'end' closes :hierarchy, so a bone named
// 'end' could not be a parent there.
TEST(AsfTest, BoneNamesThatAmcOrTheHierarchyWouldMisreadAreRefused) {
  ExpectError(ParseSmall("name b\n", "name :b\n"),
              "t.asf:24:", "bone name ':b' would be a header keyword in an AMC file");
  ExpectError(ParseSmall("name b\n", "name 2b\n"),
              "t.asf:24:", "bone name '2b' would be a frame number in an AMC file");
  ExpectError(ParseSmall("name b\n", "name -b\n"), "t.asf:24:", "would be a frame number");
  ExpectError(ParseSmall("name b\n", "name +b\n"), "t.asf:24:", "would be a frame number");
  ExpectError(ParseSmall("name b\n", "name #b\n"), "t.asf:24:", "a '#' starts a comment");
  ExpectError(ParseSmall("name a\n", "name End\n"),
              "t.asf:14:", "bone name 'End' would end :hierarchy");
  ExpectError(ParseSmall("name a\n", "name ROOT\n"), "t.asf:14:", "reserved for the root");
  // Such characters later in a name are fine.
  std::string text =
      absl::StrReplaceAll(kSmall, {{"name b\n", "name b-2:x+\n"}, {"    a b\n", "    a b-2:x+\n"}});
  absl::StatusOr<Skeleton> s = ParseAsf(text, "t.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->bones[2].name, "b-2:x+");
}

// Acclaim: '#' starts a comment anywhere on a line, and parentheses and commas separate limit
// values as whitespace does.
TEST(AsfTest, InlineCommentsAndCommasInLimits) {
  const std::string text =
      absl::StrReplaceAll(kSmall, {{"    length 2\n", "    length 2   # thigh\n"},
                                   {"    name a\n", "    name a# left\n"},
                                   {"    limits (-10 10)\n           (-20 20)\n",
                                    "    limits (-10, 10)  # rx\n           ( -20 ,20 )\n"},
                                   {"    a b\n", "    a b  # a's child\n"}});
  absl::StatusOr<Skeleton> s = ParseAsf(text, "t.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  const Bone& a = s->bones[1];
  EXPECT_EQ(a.name, "a");
  EXPECT_EQ(a.length, 2);
  ASSERT_EQ(a.limits.size(), 2u);
  EXPECT_EQ(a.limits[0], std::make_pair(-10.0, 10.0));
  EXPECT_EQ(a.limits[1], std::make_pair(-20.0, 20.0));
  EXPECT_EQ(s->bones[2].parent, 1);
  ExpectError(ParseSmall("    limits (-10 170)\n", "    limits (-10, 170, 5)\n"),
              "t.asf:29:", "pairs");
}

TEST(AsfTest, TruncatedRealFileFailsCleanlyAtEveryCut) {
  const std::string text = ReadData("35.asf");
  ASSERT_FALSE(text.empty());
  // Every cut before the final 'end' of :hierarchy leaves an incomplete file.
  const size_t last_end = text.rfind("end");
  int failures = 0, cuts = 0;
  for (size_t cut = 0; cut < last_end; cut += 97, ++cuts) {
    absl::StatusOr<Skeleton> s = ParseAsf(text.substr(0, cut), "cut.asf");
    if (!s.ok()) {
      ++failures;
      EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
      EXPECT_THAT(std::string(s.status().message()), HasSubstr("cut.asf:"));
    }
  }
  EXPECT_EQ(failures, cuts);
}

TEST(AsfTest, RadiansAreStoredAsDegrees) {
  absl::StatusOr<Skeleton> s =
      ParseAsf(absl::StrReplaceAll(
                   kSmall, {{"angle deg", "angle rad"}, {"axis 0 0 45 XYZ", "axis 0 0 1 XYZ"}}),
               "r.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_NEAR(s->bones[2].axis_deg.z(), 180.0 / M_PI, 1e-9);
  EXPECT_FALSE(s->degrees);
}

TEST(AsfTest, MissingFileIsAnError) { EXPECT_FALSE(ReadAsfFile("data/cmu/nope.asf").ok()); }

}  // namespace
}  // namespace tdbn::mocap
