// The command-line flags every tdbn client tool shares to reach a server (--server, --token,
// --tls_ca), defined once so that the tools spell and document them alike.
#ifndef TDBN_CLIENT_CONNECTION_FLAGS_H_
#define TDBN_CLIENT_CONNECTION_FLAGS_H_

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"
#include "client/motion_client.h"

namespace tdbn {

// ClientOptions from the connection flags; the token falls back to the environment variable
// TDBN_AUTH_TOKEN (so it need not appear in a process listing). `rpc_timeout` is the tool's own.
ClientOptions ClientOptionsFromFlags(absl::Duration rpc_timeout);

// INVALID_ARGUMENT naming the flag when the connection flags cannot be right, for the tool to
// report as a usage error before connecting: a --server port outside [1, 65535] (gRPC took
// 127.0.0.1:99999 for port 34463) or missing after its ':'.
absl::Status CheckConnectionFlags();

// The same check for one address: "host:port", "[v6]:port", "dns:///host:port",
// "ipv4:a.b.c.d:port,...", "ipv6:[v6]:port,..."; other gRPC schemes (unix:, vsock:, ...) and a
// host without a port are left to gRPC.
absl::Status CheckServerAddress(absl::string_view target);

}  // namespace tdbn

#endif  // TDBN_CLIENT_CONNECTION_FLAGS_H_
