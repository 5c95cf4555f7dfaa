// tdbn-server: hosts every .tdbn model in --models and serves tdbn.v1.MotionService.
#include <pthread.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>

#include "absl/flags/flag.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "core/io/model_file.h"
#include "core/util/file.h"
#include "server/server.h"
#include "tools/cli/grpc_exit.h"
#include "tools/cli/mutex_settings.h"
#include "tools/cli/usage.h"

ABSL_FLAG(std::string, models, "models",
          "Directory of .tdbn model files (name = file stem); SIGHUP reads it again");
ABSL_FLAG(std::string, listen, "0.0.0.0:50051",
          "Address to listen on: host:port, [v6 address]:port or unix:PATH (port 0 = any free "
          "port)");
ABSL_FLAG(int, max_sessions, 1000,
          "Open sessions at most; CreateSession beyond is RESOURCE_EXHAUSTED");
ABSL_FLAG(absl::Duration, idle_ttl, absl::Minutes(5), "Detached sessions are evicted after this");
ABSL_FLAG(int, max_frames_per_chunk, 64, "Cap on frames per AS_FAST_AS_READ message");
ABSL_FLAG(int, retained_frames, 256, "Frames kept per session for resuming after a disconnect");
ABSL_FLAG(int, resume_window_frames, 65536,
          "AS_FAST_AS_READ sessions: how many frames back a stream can resume from (64 generator "
          "checkpoints over them; frames older than the retained ones are made again exactly); "
          "0 = the retained frames only");
ABSL_FLAG(int, step_threads, 0,
          "Threads generating REALTIME frames and building their messages (0 = one per CPU "
          "available, at most 8)");
ABSL_FLAG(int, fast_loops, 0,
          "Pacing loops (two threads each) for AS_FAST_AS_READ streams (0 = two per CPU available, "
          "at most 16)");
ABSL_FLAG(absl::Duration, realtime_lead, absl::Milliseconds(5),
          "REALTIME frames are generated this long before they are due, so that writing a tick's "
          "frames for many sessions does not make them late (a control change applies from the "
          "first frame due after it); in [0, 20ms]");
ABSL_FLAG(std::string, tls_cert, "", "PEM certificate chain file (with --tls_key: TLS)");
ABSL_FLAG(std::string, tls_key, "", "PEM private key file");
ABSL_FLAG(absl::Duration, tls_reload_interval, absl::ZeroDuration(),
          "Read --tls_cert/--tls_key again this often (whole seconds, 1s..24h) and use a renewed "
          "pair for new connections; 0 = read once at start");
ABSL_FLAG(std::string, auth_token, "",
          "Require 'authorization: Bearer <token>' (default: env TDBN_AUTH_TOKEN; empty = none)");
ABSL_FLAG(absl::Duration, stall_timeout, absl::Seconds(20),
          "A stream whose client reads nothing for this long (its write stays blocked) is ended "
          "with DEADLINE_EXCEEDED; the session stays resumable. 0 = never");
ABSL_FLAG(int, max_receive_message_bytes, 4 << 20,
          "Largest request message accepted; larger ones fail with RESOURCE_EXHAUSTED");
ABSL_FLAG(absl::Duration, keepalive_time, absl::Seconds(30),
          "Ping a connection with calls open this often, so that a client gone without closing "
          "its connection (even one whose stream is paused) is detached; 0 = never");
ABSL_FLAG(absl::Duration, keepalive_timeout, absl::Seconds(10),
          "Close a pinged connection that has not answered within this");
ABSL_FLAG(absl::Duration, shutdown_deadline, absl::Seconds(5),
          "On SIGINT/SIGTERM, open calls are cancelled after this; in [0, 1h]");

namespace {

void Log(const std::string& line) {
  const std::string out = absl::StrCat(
      absl::FormatTime("%Y-%m-%dT%H:%M:%E3SZ", absl::Now(), absl::UTCTimeZone()), " ", line, "\n");
  std::fputs(out.c_str(), stderr);
}

}  // namespace

static int RunMain(int argc, char** argv) {
  tdbn::cli::UseReleaseMutexSettings();
  tdbn::cli::SetUsage("tdbn-server --models DIR [--listen 0.0.0.0:50051] ...");
  tdbn::cli::ParseCommandLine(argc, argv);

  // Signals are taken synchronously by this thread (sigwait); every other thread blocks them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  tdbn::server::ServerOptions options;
  options.listen = absl::GetFlag(FLAGS_listen);
  options.max_sessions = absl::GetFlag(FLAGS_max_sessions);
  options.idle_ttl = absl::GetFlag(FLAGS_idle_ttl);
  options.max_frames_per_chunk = absl::GetFlag(FLAGS_max_frames_per_chunk);
  options.retained_frames = absl::GetFlag(FLAGS_retained_frames);
  options.resume_window_frames = absl::GetFlag(FLAGS_resume_window_frames);
  options.fast_loops = absl::GetFlag(FLAGS_fast_loops);
  options.step_threads = absl::GetFlag(FLAGS_step_threads);
  options.realtime_lead = absl::GetFlag(FLAGS_realtime_lead);
  options.auth_token = absl::GetFlag(FLAGS_auth_token);
  options.stall_timeout = absl::GetFlag(FLAGS_stall_timeout);
  options.max_receive_message_bytes = absl::GetFlag(FLAGS_max_receive_message_bytes);
  options.keepalive_time = absl::GetFlag(FLAGS_keepalive_time);
  options.keepalive_timeout = absl::GetFlag(FLAGS_keepalive_timeout);
  if (options.auth_token.empty()) {
    if (const char* env = std::getenv("TDBN_AUTH_TOKEN")) options.auth_token = env;
  }
  options.shutdown_deadline = absl::GetFlag(FLAGS_shutdown_deadline);
  options.log = Log;
  const std::string cert = absl::GetFlag(FLAGS_tls_cert), key = absl::GetFlag(FLAGS_tls_key);
  // Before reading them: reading the one not given failed as "cannot open : No such file".
  if (cert.empty() != key.empty()) {
    Log(absl::StrCat("error: TLS: --tls_cert and --tls_key must be given together (only --",
                     cert.empty() ? "tls_key" : "tls_cert", " was)"));
    return 2;
  }
  if (!cert.empty()) {
    auto c = tdbn::util::ReadFile(cert, 1 << 20);
    auto k = tdbn::util::ReadFile(key, 1 << 20);
    if (!c.ok() || !k.ok()) {
      Log(absl::StrCat("error: TLS: ", (!c.ok() ? c.status() : k.status()).ToString()));
      return 2;
    }
    options.tls_cert_pem = *c;
    options.tls_key_pem = *k;
    options.tls_cert_file = cert;
    options.tls_key_file = key;
  }
  options.tls_reload_interval = absl::GetFlag(FLAGS_tls_reload_interval);
  // Flags are refused before the models load, which can take a while.
  if (absl::Status s = tdbn::server::ValidateServerOptions(options); !s.ok()) {
    Log(absl::StrCat("error: ", s.ToString()));
    return 2;
  }

  auto models = std::make_unique<tdbn::server::ModelRepository>();
  std::vector<std::string> errors;
  const std::string dir = absl::GetFlag(FLAGS_models);
  if (absl::Status s = models->LoadDirectory(dir, tdbn::io::ReadModelFile, &errors); !s.ok()) {
    Log(absl::StrCat("error: ", s.ToString()));
    return 2;
  }
  for (const std::string& e : errors) Log(absl::StrCat("skipped model ", e));
  for (const std::string& name : models->Names()) Log(absl::StrCat("loaded model ", name));
  if (models->size() == 0) Log(absl::StrCat("warning: no models loaded from ", dir));

  auto server = tdbn::server::TdbnServer::Start(std::move(models), options);
  if (!server.ok()) {
    Log(absl::StrCat("error: ", server.status().ToString()));
    return 2;
  }
  // A unix socket has no port (gRPC reports 1).
  const bool unix_socket = absl::StartsWith(options.listen, "unix");
  Log(absl::StrCat("listening on ",
                   unix_socket ? options.listen : absl::StrCat("port ", (*server)->port()),
                   options.tls_cert_pem.empty() ? "" : " (TLS)",
                   options.auth_token.empty() ? "" : " (token auth)"));
  Log(absl::StrCat("pacing ", (*server)->PacingDescription()));

  // SIGHUP reads the models directory again (new, changed and removed files); SIGINT/SIGTERM stop.
  int sig = 0;
  while (sigwait(&signals, &sig) == 0 && sig == SIGHUP) {
    absl::StatusOr<tdbn::server::ReloadReport> reload = (*server)->models()->Reload();
    if (!reload.ok()) {
      Log(absl::StrCat("SIGHUP: models not reloaded: ", reload.status().ToString()));
      continue;
    }
    for (const std::string& e : reload->errors) Log(absl::StrCat("skipped model ", e));
    for (const std::string& name : reload->added) Log(absl::StrCat("loaded model ", name));
    for (const std::string& name : reload->replaced) {
      Log(absl::StrCat("reloaded model ", name, " (open sessions keep the previous one)"));
    }
    for (const std::string& name : reload->removed) {
      Log(absl::StrCat("removed model ", name, " (open sessions stream on)"));
    }
    Log(absl::StrCat("SIGHUP: models reloaded from ", dir, ": ", (*server)->models()->size(),
                     " served, ", reload->added.size(), " added, ", reload->replaced.size(),
                     " replaced, ", reload->removed.size(), " removed, ", reload->errors.size(),
                     " skipped"));
  }
  Log(absl::StrCat("signal ", sig, ": shutting down"));
  (*server)->Shutdown(options.shutdown_deadline);
  Log("stopped");
  return 0;
}

int main(int argc, char** argv) {
  return tdbn::cli::RunThenAwaitGrpcShutdown([&] { return RunMain(argc, argv); });
}
