#include "server/server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/tls_certificate_provider.h>
#include <grpcpp/security/tls_credentials_options.h>
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/x509.h>
#include <sched.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "core/util/file.h"
#include "core/util/host_port.h"
#include "core/util/tsan_annotations.h"

namespace tdbn::server {

namespace {

// Two threads per AS_FAST_AS_READ loop, sharing each of its wakes: 64 sessions made 465-469k
// frames/s with one, 495-524k with two (one call each; 441-466k and 481-487k all on one call) on
// this project's 2-core VMs (README, Performance).
constexpr int kFastLoopThreads = 2;

// The CPUs this process may run on (a container's cpuset, taskset).
int AvailableCpus() {
  cpu_set_t cpus;
  int n = 0;
  if (sched_getaffinity(0, sizeof cpus, &cpus) == 0) n = CPU_COUNT(&cpus);
  if (n <= 0) n = static_cast<int>(std::thread::hardware_concurrency());
  return std::max(n, 1);
}

// A SIGTERM'd server is gone within this, whatever its flag says.
constexpr absl::Duration kMaxShutdownDeadline = absl::Hours(1);

absl::Status InvalidListen(absl::string_view listen, absl::string_view what) {
  return absl::InvalidArgumentError(
      absl::StrCat("listen \"", absl::CHexEscape(listen), "\": ", what,
                   " (host:port with a port in [0, 65535], [v6 address]:port, or unix:PATH)"));
}

// gRPC takes the port text modulo 2^16 (":70000" listens on 4464, ":65536" on any free port) and
// a missing one as 443, so the address is checked here, where the mistake can still be named.
absl::Status CheckListenAddress(absl::string_view listen) {
  for (absl::string_view scheme : {"unix:", "unix-abstract:"}) {
    if (absl::StartsWith(listen, scheme)) {
      return listen.size() > scheme.size() ? absl::OkStatus()
                                           : InvalidListen(listen, "no socket path");
    }
  }
  absl::StatusOr<util::HostPort> split = util::SplitHostPort(listen);
  if (!split.ok()) return InvalidListen(listen, split.status().message());
  if (!split->bracketed && absl::StrContains(split->host, ':')) {
    return InvalidListen(listen, "an IPv6 address needs brackets, e.g. [::]:50051");
  }
  if (split->host.empty()) return InvalidListen(listen, "no host");
  if (split->port.empty()) return InvalidListen(listen, "no port");
  if (!util::ParsePortNumber(split->port).has_value()) {
    return InvalidListen(listen, absl::StrCat("port \"", absl::CHexEscape(split->port),
                                              "\" is not a number in [0, 65535]"));
  }
  return absl::OkStatus();
}

// Whether a server answers on the unix socket at `path`: gRPC unlinks the path before it binds,
// so a second server on it would silently take new clients from the first one, which keeps
// serving only those it has. A leftover file nobody listens on (a killed server's) is fine.
bool UnixSocketAnswers(const std::string& path) {
  sockaddr_un address{};
  if (path.size() >= sizeof address.sun_path) return false;  // gRPC names that error itself
  address.sun_family = AF_UNIX;
  path.copy(address.sun_path, path.size());
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  const bool answers =
      connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0;
  close(fd);
  return answers;
}

// No passphrase prompt on the terminal for an encrypted key: gRPC could not use one either.
int NoPassphrase(char*, int, int, void*) { return -1; }

// The reason of OpenSSL's latest error, for a message (its queue is cleared by the caller).
std::string OpenSslReason() {
  const char* reason = ERR_reason_error_string(ERR_peek_last_error());
  return reason != nullptr ? reason : "unknown error";
}

// Parses `cert_pem` as a certificate chain and `key_pem` as a private key, and checks that the
// key is the first (leaf) certificate's: what gRPC needs of the pair, said before it is used,
// since gRPC reports a bad pair only as "cannot listen", or, reading files, not at all.
absl::Status CheckPemPair(const std::string& cert_pem, const std::string& key_pem,
                          absl::string_view cert_name, absl::string_view key_name) {
  if (cert_pem.size() > (1 << 30) || key_pem.size() > (1 << 30)) {
    return absl::InvalidArgumentError("TLS: the certificate or key is over 1 GiB");
  }
  using Bio = std::unique_ptr<BIO, decltype(&BIO_free)>;
  using X509Ptr = std::unique_ptr<X509, decltype(&X509_free)>;
  using KeyPtr = std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)>;
  absl::Status status;
  ERR_clear_error();
  Bio cert_bio(BIO_new_mem_buf(cert_pem.data(), static_cast<int>(cert_pem.size())), BIO_free);
  std::vector<X509Ptr> chain;
  while (X509* x = PEM_read_bio_X509(cert_bio.get(), nullptr, NoPassphrase, nullptr)) {
    chain.emplace_back(x, X509_free);
  }
  // The chain ends where no further PEM block starts; any other error is a broken certificate.
  const unsigned long end = ERR_peek_last_error();
  const bool clean_end =
      ERR_GET_LIB(end) == ERR_LIB_PEM && ERR_GET_REASON(end) == PEM_R_NO_START_LINE;
  if (chain.empty() && clean_end) {
    status = absl::InvalidArgumentError(
        absl::StrCat("TLS: ", cert_name, ": no PEM certificate (-----BEGIN CERTIFICATE-----)"));
  } else if (!clean_end) {
    status = absl::InvalidArgumentError(
        absl::StrCat("TLS: ", cert_name, ": not a valid PEM certificate chain (", "certificate ",
                     chain.size() + 1, ": ", OpenSslReason(), ")"));
  }
  if (status.ok()) {
    ERR_clear_error();
    Bio key_bio(BIO_new_mem_buf(key_pem.data(), static_cast<int>(key_pem.size())), BIO_free);
    KeyPtr key(PEM_read_bio_PrivateKey(key_bio.get(), nullptr, NoPassphrase, nullptr),
               EVP_PKEY_free);
    if (key == nullptr) {
      status = absl::InvalidArgumentError(
          absl::StrCat("TLS: ", key_name,
                       ": no unencrypted PEM private key in it (OpenSSL: ", OpenSslReason(), ")"));
    } else if (X509_check_private_key(chain.front().get(), key.get()) != 1) {
      status = absl::InvalidArgumentError(absl::StrCat("TLS: ", cert_name, " and ", key_name,
                                                       " do not match (the key is not the "
                                                       "certificate's)"));
    }
  }
  // gRPC's own OpenSSL calls on this thread must not find our errors.
  ERR_clear_error();
  return status;
}

absl::Status CheckTls(const ServerOptions& options) {
  const bool reload = options.tls_reload_interval > absl::ZeroDuration();
  if (!reload && options.tls_cert_pem.empty()) return absl::OkStatus();
  auto name = [](absl::string_view what, const std::string& file) {
    return file.empty() ? std::string(what) : absl::StrCat(what, " ", file);
  };
  const std::string cert_name = name("tls_cert", options.tls_cert_file),
                    key_name = name("tls_key", options.tls_key_file);
  if (!reload) {
    return CheckPemPair(options.tls_cert_pem, options.tls_key_pem, cert_name, key_name);
  }
  // What gRPC's file watcher will read first.
  absl::StatusOr<std::string> cert = util::ReadFile(options.tls_cert_file, 1 << 20);
  if (!cert.ok()) {
    return absl::Status(cert.status().code(),
                        absl::StrCat("TLS: tls_cert: ", cert.status().message()));
  }
  absl::StatusOr<std::string> key = util::ReadFile(options.tls_key_file, 1 << 20);
  if (!key.ok()) {
    return absl::Status(key.status().code(),
                        absl::StrCat("TLS: tls_key: ", key.status().message()));
  }
  return CheckPemPair(*cert, *key, cert_name, key_name);
}

}  // namespace

absl::Status ValidateServerOptions(const ServerOptions& options) {
  if (absl::Status s = CheckListenAddress(options.listen); !s.ok()) return s;
  if (options.max_sessions < 1) return absl::InvalidArgumentError("max_sessions must be >= 1");
  if (options.idle_ttl <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError("idle_ttl must be > 0");
  }
  if (options.max_frames_per_chunk < 1 || options.max_frames_per_chunk > 4096) {
    return absl::InvalidArgumentError("max_frames_per_chunk must be in [1, 4096]");
  }
  // Every session holds up to this many frames (a few hundred bytes each).
  if (options.retained_frames < 1 || options.retained_frames > 65536) {
    return absl::InvalidArgumentError("retained_frames must be in [1, 65536]");
  }
  if (options.resume_window_frames < 0 || options.resume_window_frames > (1 << 22)) {
    return absl::InvalidArgumentError("resume_window_frames must be in [0, 4194304]");
  }
  if (options.fast_loops < 0 || options.fast_loops > 64) {
    return absl::InvalidArgumentError("fast_loops must be in [0, 64]");
  }
  if (options.step_threads < 0 || options.step_threads > 256) {
    return absl::InvalidArgumentError("step_threads must be in [0, 256]");
  }
  if (options.realtime_lead < absl::ZeroDuration() ||
      options.realtime_lead > absl::Milliseconds(20)) {
    return absl::InvalidArgumentError("realtime_lead must be in [0, 20ms]");
  }
  if (options.tls_cert_pem.empty() != options.tls_key_pem.empty()) {
    return absl::InvalidArgumentError("tls_cert and tls_key must be given together");
  }
  if (options.tls_reload_interval != absl::ZeroDuration()) {
    if (options.tls_reload_interval < absl::Seconds(1) ||
        options.tls_reload_interval > absl::Hours(24) ||
        options.tls_reload_interval != absl::Trunc(options.tls_reload_interval, absl::Seconds(1))) {
      return absl::InvalidArgumentError("tls_reload_interval must be whole seconds in [1s, 24h]");
    }
    if (options.tls_cert_file.empty() || options.tls_key_file.empty()) {
      return absl::InvalidArgumentError("tls_reload_interval needs the tls_cert and tls_key files");
    }
  }
  if (options.stall_timeout < absl::ZeroDuration()) {
    return absl::InvalidArgumentError("stall_timeout must be >= 0");
  }
  if (options.keepalive_time != absl::ZeroDuration() &&
      (options.keepalive_time < absl::Seconds(1) || options.keepalive_time > absl::Hours(24))) {
    return absl::InvalidArgumentError("keepalive_time must be 0 or in [1s, 24h]");
  }
  if (options.keepalive_timeout < absl::Seconds(1) || options.keepalive_timeout > absl::Hours(1)) {
    return absl::InvalidArgumentError("keepalive_timeout must be in [1s, 1h]");
  }
  if (options.max_receive_message_bytes < 1024) {
    return absl::InvalidArgumentError("max_receive_message_bytes must be >= 1024");
  }
  // Finite: the wait is added to the clock, and an infinite deadline given by mistake (a flag
  // "inf") would hold a SIGTERM'd server up forever.
  if (!(options.shutdown_deadline >= absl::ZeroDuration() &&
        options.shutdown_deadline <= kMaxShutdownDeadline)) {
    return absl::InvalidArgumentError("shutdown_deadline must be in [0, 1h]");
  }
  if (absl::Status s = CheckTls(options); !s.ok()) return s;
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<TdbnServer>> TdbnServer::Start(
    std::unique_ptr<ModelRepository> models, const ServerOptions& options) {
  if (absl::Status status = ValidateServerOptions(options); !status.ok()) return status;
  std::unique_ptr<TdbnServer> s(new TdbnServer);
  s->models_ = std::move(models);
  RegistryOptions ro;
  ro.max_sessions = options.max_sessions;
  ro.idle_ttl_ns = absl::ToInt64Nanoseconds(options.idle_ttl);
  ro.limits.max_frames_per_chunk = options.max_frames_per_chunk;
  ro.limits.retained_frames = options.retained_frames;
  ro.limits.resume_window_frames = options.resume_window_frames;
  const int fast_loops =
      options.fast_loops > 0 ? options.fast_loops : std::min(2 * AvailableCpus(), 16);
  ro.pacing_shards = 1 + fast_loops;
  s->registry_ = std::make_unique<SessionRegistry>(s->models_.get(), ro, options.log);
  // Frames due within 1 ms are generated together, `realtime_lead` before they are due (see
  // PacingLoop).
  PacingOptions pacing{.lookahead_ns = 1000000,
                       .lead_ns = absl::ToInt64Nanoseconds(options.realtime_lead)};
  // Loop 0: REALTIME (and unstreamed sessions), by default one thread per CPU but at most 8 (chunks
  // of 32 sessions rarely find more threads work, and every thread is one more to wake); then the
  // AS_FAST_AS_READ loops.
  for (int shard = 0; shard < ro.pacing_shards; ++shard) {
    pacing.shard = shard;
    pacing.step_threads = shard > 0 ? kFastLoopThreads
                                    : (options.step_threads > 0 ? options.step_threads
                                                                : std::min(AvailableCpus(), 8));
    s->loops_.push_back(std::make_unique<PacingLoop>(s->registry_.get(), pacing));
  }
  s->service_ =
      std::make_unique<MotionServiceImpl>(s->models_.get(), s->registry_.get(), options.auth_token);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.SetMaxReceiveMessageSize(options.max_receive_message_bytes);
  if (options.keepalive_time > absl::ZeroDuration()) {
    builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS,
                               static_cast<int>(absl::ToInt64Milliseconds(options.keepalive_time)));
    builder.AddChannelArgument(
        GRPC_ARG_KEEPALIVE_TIMEOUT_MS,
        static_cast<int>(absl::ToInt64Milliseconds(options.keepalive_timeout)));
    // A paused stream sends no data: no limit on pings without data (gRPC's defaults: two, 5
    // minutes apart; 1.51 does not apply them to keepalive, later versions may) applies to it.
    builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
    builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_SENT_PING_INTERVAL_WITHOUT_DATA_MS,
                               static_cast<int>(absl::ToInt64Milliseconds(options.keepalive_time)));
  }
  // Clients' own keepalive pings (MotionClient's: 30 s by default) are welcome from every 5 s.
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 5000);
  std::shared_ptr<grpc::ServerCredentials> creds;
  if (options.tls_reload_interval > absl::ZeroDuration()) {
    // gRPC's file watcher reads the pair again every interval, off the serving threads.
    auto watcher = std::make_shared<grpc::experimental::FileWatcherCertificateProvider>(
        options.tls_key_file, options.tls_cert_file,
        static_cast<unsigned>(absl::ToInt64Seconds(options.tls_reload_interval)));
    grpc::experimental::TlsServerCredentialsOptions tls(watcher);
    tls.watch_identity_key_cert_pairs();
    creds = grpc::experimental::TlsServerCredentials(tls);
  } else if (!options.tls_cert_pem.empty()) {
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({options.tls_key_pem, options.tls_cert_pem});
    creds = grpc::SslServerCredentials(ssl);
  } else {
    creds = grpc::InsecureServerCredentials();
  }
  // gRPC sets SO_REUSEPORT by default: a second server on a port in use then "listens" too, and
  // the kernel deals new connections between two processes whose sessions are their own.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  if (absl::string_view path = options.listen;
      absl::ConsumePrefix(&path, "unix:") && UnixSocketAnswers(std::string(path))) {
    return absl::UnavailableError(
        absl::StrCat("cannot listen on ", options.listen, ": a server is listening there"));
  }
  builder.AddListeningPort(options.listen, creds, &s->port_);
  builder.RegisterService(s->service_.get());
  s->server_ = builder.BuildAndStart();
  if (s->server_ == nullptr || s->port_ == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", options.listen,
                                               " (in use, or not an address of this host)"));
  }
  s->server_->GetHealthCheckService()->SetServingStatus(true);
  s->server_->GetHealthCheckService()->SetServingStatus("tdbn.v1.MotionService", true);
  for (auto& loop : s->loops_) loop->Start();
  s->service_->StartStallWatchdog(options.stall_timeout);
  return s;
}

TdbnServer::~TdbnServer() { Shutdown(absl::Seconds(1)); }

void TdbnServer::Shutdown(absl::Duration deadline) {
  if (shut_down_) return;
  shut_down_ = true;
  if (server_ != nullptr) {
    server_->GetHealthCheckService()->SetServingStatus(false);
  }
  service_->BeginShutdown();
  if (server_ != nullptr) {
    // In absl::Time, which saturates: an infinite (or huge) deadline is then time_point::max(),
    // which gRPC takes as no deadline, where chrono's sum overflowed into an early cancel.
    server_->Shutdown(absl::ToChronoTime(absl::Now() + std::max(deadline, absl::ZeroDuration())));
    // Every stream reactor's OnDone has returned (StreamReactor::OnDone releases this): the
    // service's stream set may be destroyed.
    TDBN_HAPPENS_AFTER(service_.get());
  }
  for (auto& loop : loops_) loop->Stop();
}

std::string TdbnServer::PacingDescription() const {
  const int fast_threads = loops_.size() > 1 ? loops_[1]->options().step_threads : 0;
  return absl::StrCat("REALTIME: 1 loop x ", loops_[0]->options().step_threads,
                      " threads; AS_FAST_AS_READ: ", loops_.size() - 1, " loops x ", fast_threads,
                      " threads");
}

void TdbnServer::Wait() {
  if (server_ != nullptr) server_->Wait();
}

}  // namespace tdbn::server
