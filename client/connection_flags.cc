#include "client/connection_flags.h"

#include <algorithm>
#include <cstdlib>
#include <string>

#include "absl/flags/flag.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

ABSL_FLAG(std::string, server, "localhost:50051", "Server address host:port");
ABSL_FLAG(std::string, token, "", "Bearer token (default: env TDBN_AUTH_TOKEN)");
ABSL_FLAG(std::string, tls_ca, "", "PEM CA bundle: connect with TLS and verify against it");

namespace tdbn {
namespace {

// `address` is one "host:port", "[v6]:port" or "host" (gRPC's default port).
absl::Status CheckHostPort(absl::string_view target, absl::string_view address) {
  absl::string_view port;
  if (absl::StartsWith(address, "[")) {
    const size_t close = address.find(']');
    if (close == absl::string_view::npos) {
      return absl::InvalidArgumentError(absl::StrCat("--server ", target, ": no ']' after '['"));
    }
    absl::string_view rest = address.substr(close + 1);
    if (rest.empty()) return absl::OkStatus();
    if (!absl::ConsumePrefix(&rest, ":")) {
      return absl::InvalidArgumentError(
          absl::StrCat("--server ", target, ": expected ':PORT' after ']'"));
    }
    port = rest;
  } else {
    const size_t colon = address.find(':');
    // No port, or a bare IPv6 address (several colons): gRPC's to read.
    if (colon == absl::string_view::npos ||
        address.find(':', colon + 1) != absl::string_view::npos) {
      return absl::OkStatus();
    }
    port = address.substr(colon + 1);
  }
  int value = 0;
  const bool digits =
      !port.empty() && port.size() <= 5 &&
      std::all_of(port.begin(), port.end(), [](char c) { return absl::ascii_isdigit(c); });
  if (!digits || !absl::SimpleAtoi(port, &value) || value < 1 || value > 65535) {
    return absl::InvalidArgumentError(
        absl::StrCat("--server ", target, ": port '", port, "' is not a number in [1, 65535]"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status CheckServerAddress(absl::string_view target) {
  absl::string_view rest = target;
  if (absl::ConsumePrefix(&rest, "dns:")) {
    // dns:host:port, dns:///host:port, dns://authority/host:port
    if (absl::ConsumePrefix(&rest, "//")) {
      const size_t slash = rest.find('/');
      if (slash == absl::string_view::npos) {
        return absl::InvalidArgumentError(
            absl::StrCat("--server ", target, ": no host after dns://"));
      }
      rest = rest.substr(slash + 1);
    }
    return CheckHostPort(target, rest);
  }
  if (absl::ConsumePrefix(&rest, "ipv4:") || absl::ConsumePrefix(&rest, "ipv6:")) {
    for (absl::string_view address : absl::StrSplit(rest, ',')) {
      if (absl::Status s = CheckHostPort(target, address); !s.ok()) return s;
    }
    return absl::OkStatus();
  }
  for (absl::string_view scheme : {"unix:", "unix-abstract:", "vsock:"}) {
    if (absl::StartsWith(rest, scheme)) return absl::OkStatus();
  }
  return CheckHostPort(target, rest);
}

absl::Status CheckConnectionFlags() { return CheckServerAddress(absl::GetFlag(FLAGS_server)); }

ClientOptions ClientOptionsFromFlags(absl::Duration rpc_timeout) {
  ClientOptions options;
  options.target = absl::GetFlag(FLAGS_server);
  options.token = absl::GetFlag(FLAGS_token);
  if (options.token.empty()) {
    if (const char* env = std::getenv("TDBN_AUTH_TOKEN")) options.token = env;
  }
  options.tls_ca_file = absl::GetFlag(FLAGS_tls_ca);
  options.rpc_timeout = rpc_timeout;
  return options;
}

}  // namespace tdbn
