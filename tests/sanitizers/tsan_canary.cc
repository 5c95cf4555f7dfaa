// The tsan preset's canary: a deliberate data race between a stream's frame callback (on a gRPC
// thread, inside the client's reactor) and the main thread, with the real server in-process.
// scripts/sanitize.sh tsan runs it after the tests and fails unless TSan reports this race, so
// the annotations and suppressions (tests/sanitizers/tsan.supp) cannot hide races in our code.
// Not a CTest test: it exists to produce a report.
#include <cstdio>
#include <memory>
#include <string>
#include <utility>

#include "client/motion_client.h"
#include "server/model_repository.h"
#include "server/server.h"
#include "tests/common/test_model.h"

namespace {

// Deliberately unsynchronised: the canary's race.
int canary_unguarded_frames = 0;

void CanaryCountFrame() { ++canary_unguarded_frames; }

int Fail(const std::string& what) {
  std::fprintf(stderr, "tsan_canary: %s\n", what.c_str());
  return 1;
}

}  // namespace

int main() {
  auto models = std::make_unique<tdbn::server::ModelRepository>();
  if (!models->Add("walkrun", tdbn::testing::WalkRunModel()).ok()) return Fail("model");
  tdbn::server::ServerOptions server_options;
  server_options.listen = "127.0.0.1:0";
  auto server = tdbn::server::TdbnServer::Start(std::move(models), server_options);
  if (!server.ok()) return Fail(server.status().ToString());
  tdbn::ClientOptions client_options;
  client_options.target = "127.0.0.1:" + std::to_string((*server)->port());
  auto client = tdbn::MotionClient::Connect(client_options);
  if (!client.ok()) return Fail(client.status().ToString());
  tdbn::v1::CreateSessionRequest request;
  request.set_model("walkrun");
  auto session = (*client)->CreateSession(request);
  if (!session.ok()) return Fail(session.status().ToString());
  tdbn::StreamOptions stream_options;
  stream_options.pacing = tdbn::v1::PACING_AS_FAST_AS_READ;
  stream_options.max_frames = 200;
  stream_options.on_frame = [](const tdbn::ReceivedFrame&) { CanaryCountFrame(); };
  auto stream = (*client)->Stream(session->session_id(), std::move(stream_options));
  if (!stream.ok()) return Fail(stream.status().ToString());
  while (!(*stream)->WaitDone(absl::Milliseconds(1))) CanaryCountFrame();
  (*stream)->Finish().IgnoreError();
  std::printf("tsan_canary: %d (racy) frame counts\n", canary_unguarded_frames);
  return 0;
}
