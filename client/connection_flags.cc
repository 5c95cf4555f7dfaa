#include "client/connection_flags.h"

#include <cstdlib>
#include <string>

#include "absl/flags/flag.h"

ABSL_FLAG(std::string, server, "localhost:50051", "Server address host:port");
ABSL_FLAG(std::string, token, "", "Bearer token (default: env TDBN_AUTH_TOKEN)");
ABSL_FLAG(std::string, tls_ca, "", "PEM CA bundle: connect with TLS and verify against it");

namespace tdbn {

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
