// Splits a network address, "host:port" or "[IPv6 address]:port", into its host and port text,
// and reads a port number: the checks both the server's --listen and the client's --server make
// before gRPC sees an address (gRPC takes a port modulo 2^16). No name resolution, no sockets.
#ifndef TDBN_CORE_UTIL_HOST_PORT_H_
#define TDBN_CORE_UTIL_HOST_PORT_H_

#include <optional>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace tdbn::util {

struct HostPort {
  absl::string_view host;  // Without the brackets; may itself hold ':' when not bracketed.
  absl::string_view port;  // Empty when the address has none.
  bool has_port = false;   // A ':' follows the host, even with nothing after it.
  bool bracketed = false;  // The host was written as "[...]".
};

// Unbracketed, the port follows the last ':' (so a bare IPv6 address splits at its last group:
// callers that accept one check `host` for ':'). Bracketed, whatever follows ']' must be empty or
// ":PORT". InvalidArgument names what is wrong ("no ']' after '['", "expected ':PORT' after ']'").
absl::StatusOr<HostPort> SplitHostPort(absl::string_view address);

// The number `port` spells when it is one to five decimal digits and at most 65535; nothing else
// (no sign, no spaces, no hex).
std::optional<int> ParsePortNumber(absl::string_view port);

}  // namespace tdbn::util

#endif  // TDBN_CORE_UTIL_HOST_PORT_H_
