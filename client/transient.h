// Which ends of a gRPC stream are worth re-attaching after (a broken connection, or the server
// giving up on a reader that was away) rather than the server's considered answer: what
// MotionStream and MultiStream reconnect on.
#ifndef TDBN_CLIENT_TRANSIENT_H_
#define TDBN_CLIENT_TRANSIENT_H_

#include <grpcpp/support/status.h>

namespace tdbn::client {

// UNAVAILABLE, or INTERNAL/UNKNOWN naming a reset (where the transport noticed the break decides
// which of the three it reports).
bool IsTransient(const grpc::Status& status);

// DEADLINE_EXCEEDED: the server's stall watchdog (tdbn-server --stall_timeout) ended a stream
// whose reader took nothing for that long. Streams carry no deadline of their own, so nothing
// else ends one so. The stream sees it only once its reader is back (no read is outstanding
// while the reader is away), and the session stays open: re-attaching goes on where it stopped.
bool EndedByStallTimeout(const grpc::Status& status);

// Either of the above.
bool IsResumable(const grpc::Status& status);

}  // namespace tdbn::client

#endif  // TDBN_CLIENT_TRANSIENT_H_
