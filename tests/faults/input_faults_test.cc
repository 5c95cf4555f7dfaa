// Faults of what clients send, against the real server in-process on loopback: a session
// creation flood past the limit, oversized messages, raw garbage bytes to every method, absurd
// field values, and path-traversal model names.
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/io/model_file.h"
#include "core/util/file.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "server/model_repository.h"
#include "server/server.h"
#include "tests/common/test_model.h"
#include "tests/faults/fault_util.h"

namespace tdbn::testing {
namespace {

namespace fs = std::filesystem;
using std::chrono::seconds;
using ::testing::AnyOf;
using ::testing::HasSubstr;

std::unique_ptr<server::TdbnServer> StartServer(server::ServerOptions options = {}) {
  auto models = std::make_unique<server::ModelRepository>();
  EXPECT_TRUE(models->Add("default", WalkRunModel()).ok());
  options.listen = "127.0.0.1:0";
  auto server = server::TdbnServer::Start(std::move(models), options);
  EXPECT_TRUE(server.ok()) << server.status();
  return server.ok() ? *std::move(server) : nullptr;
}

// The server still answers.
void ExpectServing(Stub* stub) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx, seconds(5));
  v1::ListModelsResponse list;
  const grpc::Status s = stub->ListModels(&ctx, {}, &list);
  EXPECT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(list.models_size(), 1);
}

TEST(SessionFloodTest, PastTheLimitIsResourceExhaustedAndClosingFreesSlots) {
  server::ServerOptions options;
  options.max_sessions = 40;
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  constexpr int kThreads = 16, kPerThread = 12;
  std::atomic<int> created{0}, exhausted{0}, other{0};
  std::vector<std::string> ids[kThreads];
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      auto stub = Connect(server->port());  // a connection per thread
      for (int i = 0; i < kPerThread; ++i) {
        std::string id;
        const grpc::Status s = TryCreateSession(stub.get(), &id);
        if (s.ok()) {
          ++created;
          ids[t].push_back(id);
        } else if (s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
          ++exhausted;
        } else {
          ++other;
          ADD_FAILURE() << s.error_code() << " " << s.error_message();
        }
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(created, 40);
  EXPECT_EQ(exhausted, kThreads * kPerThread - 40);
  EXPECT_EQ(other, 0);
  auto stub = Connect(server->port());
  ExpectServing(stub.get());
  {
    grpc::ClientContext ctx;
    v1::GetStatsResponse stats;
    ASSERT_TRUE(stub->GetStats(&ctx, {}, &stats).ok());
    EXPECT_EQ(stats.sessions(), 40);
  }
  // Closing ten frees exactly ten slots.
  int closed = 0;
  for (auto& list : ids) {
    for (const std::string& id : list) {
      if (closed == 10) break;
      grpc::ClientContext ctx;
      v1::CloseSessionRequest req;
      req.set_session_id(id);
      v1::CloseSessionResponse resp;
      ASSERT_TRUE(stub->CloseSession(&ctx, req, &resp).ok());
      ++closed;
    }
  }
  for (int i = 0; i < 10; ++i) EXPECT_TRUE(TryCreateSession(stub.get(), nullptr).ok()) << i;
  EXPECT_EQ(TryCreateSession(stub.get(), nullptr).error_code(),
            grpc::StatusCode::RESOURCE_EXHAUSTED);
  std::printf("flood: %d threads x %d CreateSession: %d created, %d RESOURCE_EXHAUSTED\n", kThreads,
              kPerThread, created.load(), exhausted.load());
}

class MalformedInputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    server_ = StartServer();
    ASSERT_NE(server_, nullptr);
    channel_ = grpc::CreateChannel(absl::StrCat("127.0.0.1:", server_->port()),
                                   grpc::InsecureChannelCredentials());
    stub_ = v1::MotionService::NewStub(channel_);
  }

  std::unique_ptr<server::TdbnServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<Stub> stub_;
};

TEST_F(MalformedInputTest, RequestsOverTheReceiveLimitAreResourceExhausted) {
  const size_t limit = server::ServerOptions().max_receive_message_bytes;
  EXPECT_EQ(limit, size_t{4} << 20);
  {  // Unary.
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    v1::CreateSessionRequest req;
    req.set_model("default");
    req.set_start_clip(std::string(limit + 1, 'x'));
    v1::CreateSessionResponse resp;
    const grpc::Status s = stub_->CreateSession(&ctx, req, &resp);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  }
  {  // Just under the limit it is parsed, and the value rejected by name.
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    v1::CreateSessionRequest req;
    req.set_model("default");
    req.set_start_clip(std::string(limit - 64, 'x'));
    v1::CreateSessionResponse resp;
    const grpc::Status s = stub_->CreateSession(&ctx, req, &resp);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr("start_clip"));
    EXPECT_LT(s.error_message().size(), 2048u) << "the echoed value is cut";
  }
  {  // Streaming.
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    auto stream = stub_->StreamMotion(&ctx);
    Attach(stream.get(), std::string(limit + 1, 's'), v1::PACING_REALTIME);
    const grpc::Status s = Drain(stream.get());
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  }
  ExpectServing(stub_.get());
}

// Bytes that are no protobuf message at all: a field with wire type 7, a length running past the
// end, a truncated varint, a group that never ends.
const std::vector<std::string>& Garbage() {
  static const auto* garbage = new std::vector<std::string>{
      std::string("\xff\xff\xff\xff\x0f", 5), std::string("\x0a\x7f\x01", 3),
      std::string("\x08\xff\xff", 3), std::string("\x0b\x10\x01", 3)};
  return *garbage;
}

grpc::Status UnaryGarbage(grpc::GenericStub* stub, const std::string& method,
                          const std::string& bytes) {
  grpc::CompletionQueue cq;
  grpc::ClientContext ctx;
  SetDeadline(&ctx, seconds(10));
  grpc::Slice slice(bytes);
  grpc::ByteBuffer request(&slice, 1), response;
  auto call = stub->PrepareUnaryCall(&ctx, method, request, &cq);
  call->StartCall();
  grpc::Status status;
  call->Finish(&response, &status, reinterpret_cast<void*>(1));
  void* tag;
  bool ok;
  EXPECT_TRUE(cq.Next(&tag, &ok));
  return status;
}

grpc::Status StreamGarbage(grpc::GenericStub* stub, const std::string& bytes) {
  grpc::CompletionQueue cq;
  grpc::ClientContext ctx;
  SetDeadline(&ctx, seconds(10));
  void* tag;
  bool ok;
  auto call = stub->PrepareCall(&ctx, "/tdbn.v1.MotionService/StreamMotion", &cq);
  call->StartCall(reinterpret_cast<void*>(1));
  EXPECT_TRUE(cq.Next(&tag, &ok));
  grpc::Slice slice(bytes);
  grpc::ByteBuffer request(&slice, 1);
  call->Write(request, reinterpret_cast<void*>(2));
  EXPECT_TRUE(cq.Next(&tag, &ok));
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(3));
  while (cq.Next(&tag, &ok) && tag != reinterpret_cast<void*>(3)) {
  }
  return status;
}

// Each one is INVALID_ARGUMENT naming what it should have been (the server parses requests
// itself: gRPC's typed handlers would answer UNIMPLEMENTED with no message, and a stream's
// unparsable message would look like the client half-closing).
TEST_F(MalformedInputTest, GarbageBytesToEveryMethodAreErrorsAndTheServerLivesOn) {
  grpc::GenericStub generic(channel_);
  const std::vector<std::string> unary = {"ListModels", "GetModel",     "CreateSession",
                                          "GetSession", "CloseSession", "UpdateControl",
                                          "GetStats"};
  std::map<std::string, int> codes;
  for (const std::string& method : unary) {
    const std::string path = absl::StrCat("/tdbn.v1.MotionService/", method);
    // The path is right: an empty message (valid for every request type) reaches the handler.
    const grpc::Status valid = UnaryGarbage(&generic, path, "");
    EXPECT_NE(valid.error_code(), grpc::StatusCode::UNIMPLEMENTED) << method;
    for (const std::string& bytes : Garbage()) {
      const grpc::Status s = UnaryGarbage(&generic, path, bytes);
      EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT)
          << method << ": " << s.error_message();
      EXPECT_THAT(s.error_message(), HasSubstr(absl::StrCat("not a valid tdbn.v1.", method)));
      ++codes[absl::StrCat(method, " ", s.error_code(), " ", s.error_message())];
    }
  }
  for (const std::string& bytes : Garbage()) {
    const grpc::Status s = StreamGarbage(&generic, bytes);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr("not a valid tdbn.v1.StreamMotionRequest"));
    ++codes[absl::StrCat("StreamMotion ", s.error_code(), " ", s.error_message())];
  }
  for (const auto& [outcome, n] : codes) std::printf("%dx %s\n", n, outcome.c_str());
  ExpectServing(stub_.get());
}

// After a good attach, an unparsable message ends the stream with INVALID_ARGUMENT (it is not
// taken for the client half-closing, which would keep the frames flowing), and the session is
// left detached and resumable.
TEST_F(MalformedInputTest, GarbageAfterTheAttachEndsTheStreamAndKeepsTheSession) {
  grpc::GenericStub generic(channel_);
  const std::string id = CreateSession(stub_.get());
  grpc::CompletionQueue cq;
  grpc::ClientContext ctx;
  SetDeadline(&ctx, seconds(10));
  void* tag;
  bool ok;
  auto next = [&](intptr_t want) {
    EXPECT_TRUE(cq.Next(&tag, &ok));
    EXPECT_EQ(tag, reinterpret_cast<void*>(want));
    return ok;
  };
  auto call = generic.PrepareCall(&ctx, "/tdbn.v1.MotionService/StreamMotion", &cq);
  call->StartCall(reinterpret_cast<void*>(1));
  ASSERT_TRUE(next(1));
  v1::StreamMotionRequest attach;
  attach.mutable_attach()->set_session_id(id);
  attach.mutable_attach()->set_pacing(v1::PACING_REALTIME);
  grpc::Slice attach_bytes(attach.SerializeAsString());
  call->Write(grpc::ByteBuffer(&attach_bytes, 1), reinterpret_cast<void*>(2));
  ASSERT_TRUE(next(2));
  grpc::ByteBuffer reply;
  call->Read(&reply, reinterpret_cast<void*>(3));
  ASSERT_TRUE(next(3));
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(reply.Dump(&slices).ok());
  std::string bytes;
  for (const grpc::Slice& sl : slices)
    bytes.append(reinterpret_cast<const char*>(sl.begin()), sl.size());
  v1::StreamMotionResponse attached;
  ASSERT_TRUE(attached.ParseFromString(bytes));
  ASSERT_TRUE(attached.has_attached());

  grpc::Slice garbage(Garbage()[1]);
  call->Write(grpc::ByteBuffer(&garbage, 1), reinterpret_cast<void*>(4));
  next(4);
  int reads = 0;  // frames that were already on their way
  for (;; ++reads) {
    call->Read(&reply, reinterpret_cast<void*>(5));
    if (!next(5)) break;
    ASSERT_LT(reads, 1000) << "the stream did not end";
  }
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(6));
  next(6);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_THAT(status.error_message(), HasSubstr("not a valid tdbn.v1.StreamMotionRequest"));
  v1::SessionInfo info;
  EXPECT_TRUE(WaitFor([&] { return GetSession(stub_.get(), id, &info).ok() && !info.attached(); },
                      seconds(5)));
  ExpectServing(stub_.get());
}

// The status of a stream whose first message is `attach` and, if given, a second message.
grpc::Status StreamWith(Stub* stub, const v1::StreamMotionRequest& first,
                        const v1::StreamMotionRequest* second = nullptr,
                        v1::Attached* attached = nullptr) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx, seconds(10));
  auto stream = stub->StreamMotion(&ctx);
  stream->Write(first);
  v1::StreamMotionResponse resp;
  if (second != nullptr || attached != nullptr) {
    if (!stream->Read(&resp)) return stream->Finish();
    if (attached != nullptr) *attached = resp.attached();
    if (second == nullptr) {
      ctx.TryCancel();
      Drain(stream.get());
      return grpc::Status::OK;
    }
    stream->Write(*second);
  }
  return Drain(stream.get());
}

TEST_F(MalformedInputTest, AbsurdFieldValuesAreInvalidArgumentNamingTheField) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  struct Case {
    std::string field;
    std::function<void(v1::CreateSessionRequest*)> edit;
  };
  const std::vector<Case> create_cases = {
      {"initial_control.gait", [&](auto* r) { r->mutable_initial_control()->set_gait(nan); }},
      {"initial_control.gait", [&](auto* r) { r->mutable_initial_control()->set_gait(-inf); }},
      {"initial_control.mix.weights",
       [&](auto* r) {
         auto* w = r->mutable_initial_control()->mutable_mix()->add_weights();
         w->set_name("walk");
         w->set_weight(nan);
       }},
      {"init_noise", [&](auto* r) { r->set_init_noise(nan); }},
      {"init_noise", [&](auto* r) { r->set_init_noise(-1); }},
      {"feedback_noise", [&](auto* r) { r->set_feedback_noise(inf); }},
      {"start_frame", [&](auto* r) { r->set_start_frame(-5); }},
      {"start_frame", [&](auto* r) { r->set_start_frame(std::numeric_limits<int32_t>::max()); }},
  };
  for (const Case& c : create_cases) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    v1::CreateSessionRequest req;
    req.set_model("default");
    c.edit(&req);
    v1::CreateSessionResponse resp;
    const grpc::Status s = stub_->CreateSession(&ctx, req, &resp);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.field;
    EXPECT_THAT(s.error_message(), HasSubstr(c.field)) << req.ShortDebugString();
  }
  const std::string id = CreateSession(stub_.get());
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    v1::UpdateControlRequest req;
    req.set_session_id(id);
    req.mutable_control()->set_gait(nan);
    v1::UpdateControlResponse resp;
    const grpc::Status s = stub_->UpdateControl(&ctx, req, &resp);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(s.error_message(), HasSubstr("control.gait"));
  }
  // Attach.
  // A fresh session each time: a stream's detach completes after its status reached the client.
  auto attach = [&](std::function<void(v1::Attach*)> edit) {
    v1::StreamMotionRequest req;
    req.mutable_attach()->set_session_id(CreateSession(stub_.get()));
    edit(req.mutable_attach());
    return req;
  };
  for (const int64_t frame : {int64_t{-1}, std::numeric_limits<int64_t>::min()}) {
    const grpc::Status s =
        StreamWith(stub_.get(), attach([&](v1::Attach* a) { a->set_from_frame(frame); }));
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << frame;
    EXPECT_THAT(s.error_message(), HasSubstr("attach.from_frame"));
  }
  {  // Far in the future: not retained, so OUT_OF_RANGE naming the window.
    const grpc::Status s =
        StreamWith(stub_.get(), attach([](v1::Attach* a) { a->set_from_frame(int64_t{1} << 60); }));
    EXPECT_EQ(s.error_code(), grpc::StatusCode::OUT_OF_RANGE);
    EXPECT_THAT(s.error_message(), HasSubstr("attach.from_frame"));
  }
  {
    const grpc::Status s = StreamWith(
        stub_.get(), attach([](v1::Attach* a) { a->set_pacing(static_cast<v1::Pacing>(99)); }));
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(s.error_message(), HasSubstr("attach.pacing"));
  }
  {  // A huge chunk size is capped at the server's --max_frames_per_chunk (documented).
    v1::Attached attached;
    const grpc::Status s =
        StreamWith(stub_.get(), attach([](v1::Attach* a) {
                     a->set_pacing(v1::PACING_AS_FAST_AS_READ);
                     a->set_max_frames_per_chunk(std::numeric_limits<uint32_t>::max());
                   }),
                   nullptr, &attached);
    EXPECT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(attached.max_frames_per_chunk(),
              static_cast<uint32_t>(server::ServerOptions().max_frames_per_chunk));
  }
  // Mid-stream messages end the stream with the offending field named.
  struct StreamCase {
    std::string field;
    std::function<void(v1::StreamMotionRequest*)> edit;
  };
  const std::vector<StreamCase> stream_cases = {
      {"set_control.gait", [&](auto* r) { r->mutable_set_control()->set_gait(nan); }},
      {"set_control.mix.weights",
       [&](auto* r) {
         auto* w = r->mutable_set_control()->mutable_mix()->add_weights();
         w->set_name("run");
         w->set_weight(inf);
       }},
      {"perturb.delay_frames",
       [](auto* r) {
         r->mutable_perturb()->set_part(v1::BODY_PART_LEFT_LEG);
         r->mutable_perturb()->set_delay_frames(-3);
         r->mutable_perturb()->set_duration_frames(10);
       }},
      {"perturb.duration_frames",
       [](auto* r) {
         r->mutable_perturb()->set_part(v1::BODY_PART_LEFT_LEG);
         r->mutable_perturb()->set_delay_frames(3);
         r->mutable_perturb()->set_duration_frames(std::numeric_limits<int32_t>::max());
       }},
      {"perturb.part",
       [](auto* r) {
         r->mutable_perturb()->set_part(static_cast<v1::BodyPart>(77));
         r->mutable_perturb()->set_delay_frames(3);
         r->mutable_perturb()->set_duration_frames(10);
       }},
  };
  for (const StreamCase& c : stream_cases) {
    v1::StreamMotionRequest second;
    c.edit(&second);
    const grpc::Status s = StreamWith(stub_.get(), attach([](v1::Attach*) {}), &second);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.field;
    EXPECT_THAT(s.error_message(), HasSubstr(c.field));
  }
  ExpectServing(stub_.get());
}

// Model names that try to leave the models directory never resolve to a file: the server serves
// only what it loaded from DIR at start, and rejects such names outright.
TEST(PathTraversalTest, ModelNamesCannotReachOutsideTheModelsDirectory) {
  TempDir dir;
  const fs::path models = dir.path() / "models";
  WriteTestModel(models, "default");
  WriteTestModel(dir.path(), "x");  // a valid model just outside DIR: "../x" from inside
  const fs::path outside = dir.path() / "x.tdbn";
  const auto outside_mtime = fs::last_write_time(outside);
  const std::string outside_bytes = *util::ReadFile(outside.string());
  auto repository = std::make_unique<server::ModelRepository>();
  std::vector<std::string> errors;
  ASSERT_TRUE(repository->LoadDirectory(models.string(), io::ReadModelFile, &errors).ok());
  EXPECT_TRUE(errors.empty());
  server::ServerOptions options;
  options.listen = "127.0.0.1:0";
  auto server = server::TdbnServer::Start(std::move(repository), options);
  ASSERT_TRUE(server.ok()) << server.status();
  auto stub = Connect((*server)->port());
  const std::vector<std::string> names = {"../x",
                                          "/etc/passwd",
                                          "a/../../b",
                                          "%2e%2e",
                                          "%2e%2e%2fx",
                                          "..",
                                          "../x.tdbn",
                                          "./default",
                                          "models/default",
                                          "default/",
                                          std::string("default\0x", 9),
                                          "..\\x",
                                          "~/x",
                                          ""};
  for (const std::string& name : names) {
    {
      grpc::ClientContext ctx;
      SetDeadline(&ctx);
      v1::GetModelRequest req;
      req.set_model(name);
      v1::GetModelResponse resp;
      const grpc::Status s = stub->GetModel(&ctx, req, &resp);
      EXPECT_THAT(s.error_code(),
                  AnyOf(grpc::StatusCode::NOT_FOUND, grpc::StatusCode::INVALID_ARGUMENT))
          << name;
    }
    std::string id;
    const grpc::Status s = TryCreateSession(stub.get(), &id, name);
    EXPECT_THAT(s.error_code(),
                AnyOf(grpc::StatusCode::NOT_FOUND, grpc::StatusCode::INVALID_ARGUMENT))
        << name;
  }
  // The outside file was not touched, DIR gained nothing, and only DIR's model is served.
  EXPECT_EQ(fs::last_write_time(outside), outside_mtime);
  EXPECT_EQ(*util::ReadFile(outside.string()), outside_bytes);
  std::vector<std::string> in_dir;
  for (const auto& e : fs::directory_iterator(models)) in_dir.push_back(e.path().filename());
  EXPECT_EQ(in_dir, (std::vector<std::string>{"default.tdbn"}));
  grpc::ClientContext ctx;
  v1::ListModelsResponse list;
  ASSERT_TRUE(stub->ListModels(&ctx, {}, &list).ok());
  ASSERT_EQ(list.models_size(), 1);
  EXPECT_EQ(list.models(0).name(), "default");
  (*server)->Shutdown(absl::Seconds(1));
}

}  // namespace
}  // namespace tdbn::testing
