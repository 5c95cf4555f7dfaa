// Which ends of a gRPC stream are a broken connection, worth re-attaching after, rather than the
// server's considered answer: what MotionStream and MultiStream reconnect on.
#ifndef TDBN_CLIENT_TRANSIENT_H_
#define TDBN_CLIENT_TRANSIENT_H_

#include <grpcpp/support/status.h>

namespace tdbn::client {

// UNAVAILABLE, or INTERNAL/UNKNOWN naming a reset (where the transport noticed the break decides
// which of the three it reports).
bool IsTransient(const grpc::Status& status);

}  // namespace tdbn::client

#endif  // TDBN_CLIENT_TRANSIENT_H_
