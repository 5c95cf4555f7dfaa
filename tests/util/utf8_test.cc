#include "core/util/utf8.h"

#include <string>
#include <unordered_set>

#include "gtest/gtest.h"

namespace tdbn::util {
namespace {

// The encoder is RFC 3629's table, written independently of the validator.
std::string Encode(uint32_t code) {
  std::string out;
  if (code < 0x80) {
    out.push_back(static_cast<char>(code));
  } else if (code < 0x800) {
    out.push_back(static_cast<char>(0xc0 | (code >> 6)));
    out.push_back(static_cast<char>(0x80 | (code & 0x3f)));
  } else if (code < 0x10000) {
    out.push_back(static_cast<char>(0xe0 | (code >> 12)));
    out.push_back(static_cast<char>(0x80 | ((code >> 6) & 0x3f)));
    out.push_back(static_cast<char>(0x80 | (code & 0x3f)));
  } else {
    out.push_back(static_cast<char>(0xf0 | (code >> 18)));
    out.push_back(static_cast<char>(0x80 | ((code >> 12) & 0x3f)));
    out.push_back(static_cast<char>(0x80 | ((code >> 6) & 0x3f)));
    out.push_back(static_cast<char>(0x80 | (code & 0x3f)));
  }
  return out;
}

bool IsSurrogate(uint32_t code) { return code >= 0xd800 && code <= 0xdfff; }

// Every string of up to three bytes: valid exactly when it splits into encodings of scalar values.
TEST(Utf8Test, AgreesWithTheEncoderOnEveryStringOfUpToThreeBytes) {
  std::unordered_set<std::string> encodings;
  for (uint32_t code = 0; code < 0x10000; ++code) {
    if (!IsSurrogate(code)) encodings.insert(Encode(code));
  }
  auto one = [&](const std::string& s) { return encodings.count(s) > 0; };
  auto two = [&](const std::string& s) {
    return one(s) || (one(s.substr(0, 1)) && one(s.substr(1)));
  };
  auto three = [&](const std::string& s) {
    return one(s) || (one(s.substr(0, 1)) && two(s.substr(1))) ||
           (one(s.substr(0, 2)) && one(s.substr(2)));
  };
  int valid = 0;
  for (int a = 0; a < 256; ++a) {
    const std::string s1(1, static_cast<char>(a));
    ASSERT_EQ(IsValidUtf8(s1), one(s1)) << a;
    for (int b = 0; b < 256; ++b) {
      const std::string s2 = s1 + static_cast<char>(b);
      ASSERT_EQ(IsValidUtf8(s2), two(s2)) << a << " " << b;
      for (int c = 0; c < 256; ++c) {
        const std::string s3 = s2 + static_cast<char>(c);
        const bool v3 = three(s3);
        valid += v3;
        ASSERT_EQ(IsValidUtf8(s3), v3) << a << " " << b << " " << c;
      }
    }
  }
  EXPECT_GT(valid, 128 * 128 * 128);  // the oracle is not vacuous
}

TEST(Utf8Test, FourByteFormsUpToTheLastScalarValueOnly) {
  for (uint32_t code = 0x10000; code <= 0x10ffff; code += 0x101) {
    EXPECT_TRUE(IsValidUtf8(Encode(code))) << code;
  }
  EXPECT_TRUE(IsValidUtf8(Encode(0x10ffff)));
  EXPECT_FALSE(IsValidUtf8("\xf4\x90\x80\x80"));  // U+110000
  EXPECT_FALSE(IsValidUtf8("\xf0\x8f\xbf\xbf"));  // overlong U+FFFF
  EXPECT_FALSE(IsValidUtf8("\xf0\x90\x80"));      // cut short
  EXPECT_FALSE(IsValidUtf8("\xf8\x88\x80\x80\x80"));
  EXPECT_TRUE(IsValidUtf8(""));
  EXPECT_TRUE(IsValidUtf8("walk \xc3\xa9t\xc3\xa9 \xe2\x86\x92 run"));
  EXPECT_FALSE(
      IsValidUtf8("w\xff"
                  "alk"));
}

}  // namespace
}  // namespace tdbn::util
