#include "client/connection_flags.h"

#include <cstdlib>
#include <optional>
#include <string>

#include "absl/flags/flag.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/util/host_port.h"

ABSL_FLAG(std::string, server, "localhost:50051", "Server address host:port");
ABSL_FLAG(std::string, token, "", "Bearer token (default: env TDBN_AUTH_TOKEN)");
ABSL_FLAG(std::string, tls_ca, "", "PEM CA bundle: connect with TLS and verify against it");

namespace tdbn {
namespace {

// `address` is one "host:port", "[v6]:port" or "host" (gRPC's default port).
absl::Status CheckHostPort(absl::string_view target, absl::string_view address) {
  absl::StatusOr<util::HostPort> split = util::SplitHostPort(address);
  if (!split.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--server ", target, ": ", split.status().message()));
  }
  // No port, or a bare IPv6 address (several colons): gRPC's to read.
  if (!split->has_port || (!split->bracketed && absl::StrContains(split->host, ':'))) {
    return absl::OkStatus();
  }
  const std::optional<int> port = util::ParsePortNumber(split->port);
  if (!port.has_value() || *port < 1) {
    return absl::InvalidArgumentError(absl::StrCat("--server ", target, ": port '", split->port,
                                                   "' is not a number in [1, 65535]"));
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
