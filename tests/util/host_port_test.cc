#include "core/util/host_port.h"

#include "gtest/gtest.h"

namespace tdbn::util {
namespace {

TEST(SplitHostPort, HostAndPort) {
  absl::StatusOr<HostPort> split = SplitHostPort("example.org:50051");
  ASSERT_TRUE(split.ok()) << split.status();
  EXPECT_EQ(split->host, "example.org");
  EXPECT_EQ(split->port, "50051");
  EXPECT_TRUE(split->has_port);
  EXPECT_FALSE(split->bracketed);
}

TEST(SplitHostPort, NoPort) {
  absl::StatusOr<HostPort> split = SplitHostPort("example.org");
  ASSERT_TRUE(split.ok());
  EXPECT_EQ(split->host, "example.org");
  EXPECT_FALSE(split->has_port);
  EXPECT_TRUE(split->port.empty());
}

TEST(SplitHostPort, EmptyPortAfterColonCountsAsAPort) {
  absl::StatusOr<HostPort> split = SplitHostPort("example.org:");
  ASSERT_TRUE(split.ok());
  EXPECT_TRUE(split->has_port);
  EXPECT_TRUE(split->port.empty());
}

TEST(SplitHostPort, BareIpv6SplitsAtTheLastColon) {
  absl::StatusOr<HostPort> split = SplitHostPort("::1:50051");
  ASSERT_TRUE(split.ok());
  EXPECT_EQ(split->host, "::1");
  EXPECT_EQ(split->port, "50051");
  EXPECT_FALSE(split->bracketed);
}

TEST(SplitHostPort, BracketedIpv6) {
  absl::StatusOr<HostPort> split = SplitHostPort("[::1]:443");
  ASSERT_TRUE(split.ok());
  EXPECT_EQ(split->host, "::1");
  EXPECT_EQ(split->port, "443");
  EXPECT_TRUE(split->bracketed);
  EXPECT_TRUE(split->has_port);

  split = SplitHostPort("[fe80::1]");
  ASSERT_TRUE(split.ok());
  EXPECT_EQ(split->host, "fe80::1");
  EXPECT_FALSE(split->has_port);
}

TEST(SplitHostPort, BadBrackets) {
  absl::StatusOr<HostPort> split = SplitHostPort("[::1:443");
  ASSERT_FALSE(split.ok());
  EXPECT_EQ(split.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(split.status().message(), "no ']' after '['");

  split = SplitHostPort("[::1]443");
  ASSERT_FALSE(split.ok());
  EXPECT_EQ(split.status().message(), "expected ':PORT' after ']'");
}

TEST(ParsePortNumber, AcceptsZeroToMax) {
  EXPECT_EQ(ParsePortNumber("0"), 0);
  EXPECT_EQ(ParsePortNumber("1"), 1);
  EXPECT_EQ(ParsePortNumber("50051"), 50051);
  EXPECT_EQ(ParsePortNumber("65535"), 65535);
  EXPECT_EQ(ParsePortNumber("00080"), 80);
}

TEST(ParsePortNumber, RefusesWhatGrpcWouldWrapOrMisread) {
  for (const char* bad :
       {"", "65536", "70000", "123456", "-1", "+80", " 80", "80 ", "0x50", "8o", "1e3", "99999"}) {
    EXPECT_FALSE(ParsePortNumber(bad).has_value()) << bad;
  }
}

}  // namespace
}  // namespace tdbn::util
