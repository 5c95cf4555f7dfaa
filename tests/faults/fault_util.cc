#include "tests/faults/fault_util.h"

#include <stdlib.h>

#include <cstdio>

#include "core/io/model_file.h"
#include "gtest/gtest.h"
#include "tests/common/test_model.h"

namespace tdbn::testing {

namespace fs = std::filesystem;

TempDir::TempDir() {
  std::string pattern = ::testing::TempDir() + "tdbn_faults_XXXXXX";
  if (mkdtemp(pattern.data()) == nullptr) std::abort();
  path_ = pattern;
}

TempDir::~TempDir() {
  std::error_code ignored;
  fs::remove_all(path_, ignored);
}

void WriteTestModel(const fs::path& dir, const std::string& name) {
  fs::create_directories(dir);
  const absl::Status s = io::WriteModelFile(*WalkRunModel(), (dir / (name + ".tdbn")).string());
  ASSERT_TRUE(s.ok()) << s;
}

ServerProcess::ServerProcess(const fs::path& models_dir, const fs::path& log_dir,
                             std::vector<std::string> extra_flags) {
  std::vector<std::string> argv = {BinaryDir() + "/server/tdbn-server", "--models",
                                   models_dir.string(), "--listen", "127.0.0.1:0"};
  argv.insert(argv.end(), extra_flags.begin(), extra_flags.end());
  process_ = std::make_unique<Subprocess>(argv, log_dir);
  port_ = WaitForListeningPort(*process_);
}

std::unique_ptr<Stub> Connect(int port) {
  return v1::MotionService::NewStub(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials()));
}

void SetDeadline(grpc::ClientContext* ctx, std::chrono::milliseconds timeout) {
  ctx->set_deadline(std::chrono::system_clock::now() + timeout);
}

grpc::Status TryCreateSession(Stub* stub, std::string* id, const std::string& model) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::CreateSessionRequest req;
  req.set_model(model);
  req.set_seed(5);
  req.mutable_initial_control()->set_named("walk");
  v1::CreateSessionResponse resp;
  grpc::Status s = stub->CreateSession(&ctx, req, &resp);
  if (s.ok() && id != nullptr) *id = resp.session_id();
  return s;
}

std::string CreateSession(Stub* stub) {
  std::string id;
  const grpc::Status s = TryCreateSession(stub, &id);
  EXPECT_TRUE(s.ok()) << s.error_message();
  return id;
}

grpc::Status GetSession(Stub* stub, const std::string& id, v1::SessionInfo* info) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::GetSessionRequest req;
  req.set_session_id(id);
  v1::GetSessionResponse resp;
  grpc::Status s = stub->GetSession(&ctx, req, &resp);
  if (s.ok()) *info = resp.session();
  return s;
}

bool Attach(Stream* stream, const std::string& id, v1::Pacing pacing,
            std::optional<int64_t> from_frame, v1::Attached* attached) {
  v1::StreamMotionRequest req;
  req.mutable_attach()->set_session_id(id);
  req.mutable_attach()->set_pacing(pacing);
  if (from_frame) req.mutable_attach()->set_from_frame(*from_frame);
  if (!stream->Write(req)) return false;
  if (attached == nullptr) return true;
  v1::StreamMotionResponse resp;
  if (!stream->Read(&resp) || !resp.has_attached()) return false;
  *attached = resp.attached();
  return true;
}

std::vector<v1::Frame> ReadFrames(Stream* stream, int n) {
  std::vector<v1::Frame> out;
  v1::StreamMotionResponse resp;
  while (static_cast<int>(out.size()) < n && stream->Read(&resp)) {
    for (const auto& f : resp.frames().frames()) out.push_back(f);
  }
  return out;
}

grpc::Status Drain(Stream* stream) {
  v1::StreamMotionResponse resp;
  while (stream->Read(&resp)) {
  }
  return stream->Finish();
}

}  // namespace tdbn::testing
