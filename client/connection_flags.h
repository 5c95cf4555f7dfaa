// The command-line flags every tdbn client tool shares to reach a server (--server, --token,
// --tls_ca), defined once so that the tools spell and document them alike.
#ifndef TDBN_CLIENT_CONNECTION_FLAGS_H_
#define TDBN_CLIENT_CONNECTION_FLAGS_H_

#include "absl/time/time.h"
#include "client/motion_client.h"

namespace tdbn {

// ClientOptions from the connection flags; the token falls back to the environment variable
// TDBN_AUTH_TOKEN (so it need not appear in a process listing). `rpc_timeout` is the tool's own.
ClientOptions ClientOptionsFromFlags(absl::Duration rpc_timeout);

}  // namespace tdbn

#endif  // TDBN_CLIENT_CONNECTION_FLAGS_H_
