// A running tdbn server: models, session registry, pacing loop, the gRPC service with health
// checks and reflection. Used by the tdbn-server binary and by tests (port 0 = pick a free port).
#ifndef TDBN_SERVER_SERVER_H_
#define TDBN_SERVER_SERVER_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "server/model_repository.h"
#include "server/motion_service.h"
#include "server/pacing_loop.h"
#include "server/session_registry.h"

namespace grpc {
class Server;
}

namespace tdbn::server {

struct ServerOptions {
  // host:port ([v6 address]:port for IPv6; port in [0, 65535], 0 = any free port), or
  // unix:PATH.
  std::string listen = "0.0.0.0:50051";
  int max_sessions = 1000;
  absl::Duration idle_ttl = absl::Minutes(5);
  int max_frames_per_chunk = 64;
  int retained_frames = 256;  // in [1, 65536]
  // How far back an AS_FAST_AS_READ stream can resume from, in frames: its session keeps 64
  // generator checkpoints over them, so that a resume from before the retained frames (a client
  // that read far less than its connection had buffered) makes them again exactly
  // (SessionLimits). 0 = the retained frames only. In [0, 4194304].
  int resume_window_frames = 65536;
  // Threads that generate REALTIME frames (and build their messages), in [0, 256]; 0 = one per
  // CPU the process may run on, at most 8. Each wake of the REALTIME pacing loop is shared by them
  // (PacingLoop).
  int step_threads = 0;
  // Pacing loops (of two threads each) for AS_FAST_AS_READ streams, dealt to them in turn, in
  // [0, 64]; 0 = two per CPU, at most 16. They never wait for each other: a loop's threads spend
  // part of their time blocked in gRPC's write path or preempted by the clients' I/O, and other
  // runnable loops keep the cores generating meanwhile.
  int fast_loops = 0;
  // REALTIME frames are generated this long before they are due, so that generating and writing
  // a tick's frames for thousands of sessions does not make the last of them late; a change of
  // control then applies from the first frame due more than this after it. In [0, 20 ms].
  absl::Duration realtime_lead = absl::Milliseconds(5);
  std::string tls_cert_pem;  // both empty = plaintext
  std::string tls_key_pem;
  // With an interval above zero the server reads the certificate chain and key from these files,
  // again that often, and uses a changed pair for new connections (open ones keep theirs), so a
  // renewed certificate needs no restart; the PEMs above are then not used. Whole seconds in
  // [1 s, 1 day]; zero = the PEMs above, read once. Either way the pair is checked at Start (PEM
  // that parses, a key that is the certificate's), since gRPC takes a bad pair without a word in
  // reload mode and fails every handshake after.
  std::string tls_cert_file, tls_key_file;
  absl::Duration tls_reload_interval = absl::ZeroDuration();
  std::string auth_token;  // empty = no authentication
  // A stream whose write has not completed for this long (its client stopped reading) is ended
  // with DEADLINE_EXCEEDED; the session stays resumable. Zero = never.
  absl::Duration stall_timeout = absl::Seconds(20);
  // Largest request message accepted; a larger one fails with RESOURCE_EXHAUSTED.
  int max_receive_message_bytes = 4 << 20;
  // HTTP/2 keepalive: a connection with calls open is pinged every keepalive_time and closed
  // when a ping is not answered within keepalive_timeout, so a client whose host or network
  // vanished without closing its connection (a paused stream writes nothing) is detached and its
  // session becomes resumable and idle-evictable. Zero = no pings. Clients may ping every 5 s or
  // less often.
  absl::Duration keepalive_time = absl::Seconds(30);
  absl::Duration keepalive_timeout = absl::Seconds(10);
  // How long the tdbn-server binary's Shutdown waits for open calls, in [0, 1 h].
  absl::Duration shutdown_deadline = absl::Seconds(5);
  EventLog log;  // session events; null = silent
};

// OK if Start would accept `options`; otherwise INVALID_ARGUMENT naming the option (or the TLS
// file that cannot be read, with its own code). Lets a binary refuse its flags before loading
// models.
absl::Status ValidateServerOptions(const ServerOptions& options);

class TdbnServer {
 public:
  static absl::StatusOr<std::unique_ptr<TdbnServer>> Start(std::unique_ptr<ModelRepository> models,
                                                           const ServerOptions& options);
  ~TdbnServer();

  int port() const { return port_; }
  // E.g. "REALTIME: 1 loop x 2 threads; AS_FAST_AS_READ: 4 loops x 2 threads" (for the log).
  std::string PacingDescription() const;
  // Stops accepting, ends open streams with UNAVAILABLE "server shutting down", waits for calls
  // to finish up to `deadline` (negative = 0, InfiniteDuration = as long as they take), then
  // cancels what is left. Idempotent.
  void Shutdown(absl::Duration deadline);
  void Wait();

  SessionRegistry* registry() { return registry_.get(); }
  // The hosted models; ModelRepository::Reload reads their directory again while serving.
  ModelRepository* models() { return models_.get(); }

 private:
  TdbnServer() = default;
  std::unique_ptr<ModelRepository> models_;
  std::unique_ptr<SessionRegistry> registry_;
  std::vector<std::unique_ptr<PacingLoop>> loops_;
  std::unique_ptr<MotionServiceImpl> service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  bool shut_down_ = false;
};

}  // namespace tdbn::server

#endif  // TDBN_SERVER_SERVER_H_
