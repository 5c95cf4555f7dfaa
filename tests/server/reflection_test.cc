// What grpcurl-style tools rely on: a client with none of tdbn's protos compiled in finds
// MotionService through server reflection, builds every message from the descriptors the server
// sends, and drives a session (create, stream, steer, close) over a generic stub.
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "google/protobuf/descriptor.h"
#include "google/protobuf/descriptor.pb.h"
#include "google/protobuf/descriptor_database.h"
#include "google/protobuf/dynamic_message.h"
#include "google/protobuf/text_format.h"
#include "gtest/gtest.h"
#include "server/server.h"
#include "tdbn/v1/motion_service.pb.h"
#include "tests/common/test_model.h"

namespace tdbn::server {
namespace {

namespace pb = ::google::protobuf;

// One call on its own completion queue, each operation waited for: enough for a test client.
class BlockingCall {
 public:
  BlockingCall(grpc::GenericStub* stub, const std::string& method) {
    ctx_.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    call_ = stub->PrepareCall(&ctx_, method, &cq_);
    call_->StartCall(this);
    ok_ = Wait();
  }
  ~BlockingCall() {
    if (!finished_) {
      ctx_.TryCancel();
      Finish();
    }
    cq_.Shutdown();
    void* tag;
    bool ok;
    while (cq_.Next(&tag, &ok)) {
    }
  }
  bool ok() const { return ok_; }

  bool Write(const pb::Message& message) {
    const std::string bytes = message.SerializeAsString();
    grpc::Slice slice(bytes);
    grpc::ByteBuffer buffer(&slice, 1);
    call_->Write(buffer, this);
    return Wait();
  }
  // The call's status, once the server has ended it.
  grpc::Status Finish() {
    grpc::Status status;
    call_->Finish(&status, this);
    Wait();
    finished_ = true;
    return status;
  }
  bool WritesDone() {
    call_->WritesDone(this);
    return Wait();
  }
  // Parses the next message into `message`; false at the end of the stream or on a parse error.
  bool Read(pb::Message* message) {
    grpc::ByteBuffer buffer;
    call_->Read(&buffer, this);
    if (!Wait()) return false;
    std::vector<grpc::Slice> slices;
    if (!buffer.Dump(&slices).ok()) return false;
    std::string bytes;
    for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
    return message->ParseFromString(bytes);
  }

 private:
  bool Wait() {
    void* tag;
    bool ok = false;
    return cq_.Next(&tag, &ok) && ok;
  }
  grpc::ClientContext ctx_;
  grpc::CompletionQueue cq_;
  std::unique_ptr<grpc::GenericClientAsyncReaderWriter> call_;
  bool ok_ = false;
  bool finished_ = false;
};

// Messages by full name from one pool, built from text.
class Messages {
 public:
  explicit Messages(const pb::DescriptorPool* pool) : pool_(pool), factory_(pool) {}
  std::unique_ptr<pb::Message> New(const std::string& type, const std::string& text = "") {
    const pb::Descriptor* descriptor = pool_->FindMessageTypeByName(type);
    EXPECT_NE(descriptor, nullptr) << type;
    if (descriptor == nullptr) return nullptr;
    std::unique_ptr<pb::Message> message(factory_.GetPrototype(descriptor)->New());
    EXPECT_TRUE(pb::TextFormat::ParseFromString(text, message.get())) << type << ": " << text;
    return message;
  }

 private:
  const pb::DescriptorPool* pool_;
  pb::DynamicMessageFactory factory_;
};

// Reads a scalar or message field by a dotted path ("session.next_frame").
const pb::Message& Sub(const pb::Message& m, const std::string& name) {
  const pb::FieldDescriptor* f = m.GetDescriptor()->FindFieldByName(name);
  EXPECT_NE(f, nullptr) << m.GetTypeName() << "." << name;
  return m.GetReflection()->GetMessage(m, f);
}
std::string String(const pb::Message& m, const std::string& name) {
  return m.GetReflection()->GetString(m, m.GetDescriptor()->FindFieldByName(name));
}
int32_t Int32(const pb::Message& m, const std::string& name) {
  return m.GetReflection()->GetInt32(m, m.GetDescriptor()->FindFieldByName(name));
}
int64_t Int64(const pb::Message& m, const std::string& name) {
  return m.GetReflection()->GetInt64(m, m.GetDescriptor()->FindFieldByName(name));
}
int Count(const pb::Message& m, const std::string& name) {
  return m.GetReflection()->FieldSize(m, m.GetDescriptor()->FindFieldByName(name));
}
const pb::Message& At(const pb::Message& m, const std::string& name, int i) {
  return m.GetReflection()->GetRepeatedMessage(m, m.GetDescriptor()->FindFieldByName(name), i);
}
bool Has(const pb::Message& m, const std::string& name) {
  return m.GetReflection()->HasField(m, m.GetDescriptor()->FindFieldByName(name));
}

constexpr char kReflection[] = "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo";

class ReflectionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto models = std::make_unique<ModelRepository>();
    ASSERT_TRUE(models->Add("walkrun", testing::WalkRunModel()).ok());
    ServerOptions options;
    options.listen = "127.0.0.1:0";
    auto server = TdbnServer::Start(std::move(models), options);
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    stub_ = std::make_unique<grpc::GenericStub>(grpc::CreateChannel(
        "127.0.0.1:" + std::to_string(server_->port()), grpc::InsecureChannelCredentials()));
  }

  // One request on the reflection stream, as grpcurl sends it.
  std::unique_ptr<pb::Message> Reflect(const std::string& request_text) {
    auto request = reflection_.New("grpc.reflection.v1alpha.ServerReflectionRequest", request_text);
    auto response = reflection_.New("grpc.reflection.v1alpha.ServerReflectionResponse");
    if (request == nullptr || response == nullptr) return nullptr;
    BlockingCall call(stub_.get(), kReflection);
    EXPECT_TRUE(call.ok());
    EXPECT_TRUE(call.Write(*request));
    EXPECT_TRUE(call.Read(response.get()));
    return response;
  }

  // The file defining `symbol` and every file it imports, as the server describes them.
  std::vector<pb::FileDescriptorProto> FilesOf(const std::string& symbol) {
    auto response = Reflect("file_containing_symbol: '" + symbol + "'");
    std::vector<pb::FileDescriptorProto> files;
    if (response == nullptr) return files;
    EXPECT_FALSE(Has(*response, "error_response")) << response->DebugString();
    if (!Has(*response, "file_descriptor_response")) return files;
    const pb::Message& fd = Sub(*response, "file_descriptor_response");
    const pb::Reflection* r = fd.GetReflection();
    const pb::FieldDescriptor* bytes = fd.GetDescriptor()->FindFieldByName("file_descriptor_proto");
    for (int i = 0; i < r->FieldSize(fd, bytes); ++i) {
      pb::FileDescriptorProto file;
      EXPECT_TRUE(file.ParseFromString(r->GetRepeatedString(fd, bytes, i)));
      files.push_back(file);
    }
    return files;
  }

  std::unique_ptr<pb::Message> Unary(Messages* messages, const std::string& method,
                                     const std::string& request_text) {
    const pb::MethodDescriptor* m = service_->FindMethodByName(method);
    EXPECT_NE(m, nullptr) << method;
    if (m == nullptr) return nullptr;
    auto request = messages->New(m->input_type()->full_name(), request_text);
    auto response = messages->New(m->output_type()->full_name());
    BlockingCall call(stub_.get(), "/" + service_->full_name() + "/" + method);
    EXPECT_TRUE(call.ok() && call.Write(*request) && call.WritesDone() && call.Read(response.get()))
        << method;
    const grpc::Status status = call.Finish();
    EXPECT_TRUE(status.ok()) << method << ": " << status.error_message();
    return response;
  }

  std::unique_ptr<TdbnServer> server_;
  std::unique_ptr<grpc::GenericStub> stub_;
  // The reflection protocol's own messages come from the process's generated pool (grpcurl has
  // them compiled in too), never tdbn's. A member, so that it outlives the messages the tests build
  // from it.
  Messages reflection_{pb::DescriptorPool::generated_pool()};
  const pb::ServiceDescriptor* service_ = nullptr;
};

TEST_F(ReflectionTest, ListsTheServices) {
  auto response = Reflect("list_services: ''");
  ASSERT_NE(response, nullptr);
  ASSERT_TRUE(Has(*response, "list_services_response")) << response->DebugString();
  const pb::Message& list = Sub(*response, "list_services_response");
  std::set<std::string> names;
  for (int i = 0; i < Count(list, "service"); ++i)
    names.insert(String(At(list, "service", i), "name"));
  EXPECT_TRUE(names.count("tdbn.v1.MotionService")) << list.DebugString();
  EXPECT_TRUE(names.count("grpc.health.v1.Health")) << list.DebugString();
  EXPECT_TRUE(names.count("grpc.reflection.v1alpha.ServerReflection")) << list.DebugString();
}

TEST_F(ReflectionTest, DescribesTheServiceExactlyAsTheProtoFile) {
  const auto files = FilesOf("tdbn.v1.MotionService");
  pb::FileDescriptorProto compiled;
  v1::CreateSessionRequest::descriptor()->file()->CopyTo(&compiled);
  bool found = false;
  for (const auto& file : files) {
    if (file.name() != compiled.name()) continue;
    found = true;
    EXPECT_EQ(file.SerializeAsString(), compiled.SerializeAsString());
  }
  EXPECT_TRUE(found) << "no " << compiled.name() << " among " << files.size() << " files";
  // An unknown symbol is an error in the reflection stream's own terms (the call goes on).
  auto unknown = Reflect("file_containing_symbol: 'tdbn.v1.NoSuchService'");
  ASSERT_NE(unknown, nullptr);
  ASSERT_TRUE(Has(*unknown, "error_response")) << unknown->DebugString();
  EXPECT_EQ(Int32(Sub(*unknown, "error_response"), "error_code"), grpc::StatusCode::NOT_FOUND);
}

TEST_F(ReflectionTest, AClientWithoutTheProtosStreamsAndSteersASession) {
  pb::SimpleDescriptorDatabase database;
  for (const auto& file : FilesOf("tdbn.v1.MotionService")) ASSERT_TRUE(database.Add(file));
  pb::DescriptorPool pool(&database);
  service_ = pool.FindServiceByName("tdbn.v1.MotionService");
  ASSERT_NE(service_, nullptr);
  ASSERT_NE(service_->file()->pool(), pb::DescriptorPool::generated_pool());
  const pb::MethodDescriptor* stream = service_->FindMethodByName("StreamMotion");
  ASSERT_NE(stream, nullptr);
  EXPECT_TRUE(stream->client_streaming() && stream->server_streaming());
  Messages messages(&pool);

  auto models = Unary(&messages, "ListModels", "");
  ASSERT_NE(models, nullptr);
  ASSERT_EQ(Count(*models, "models"), 1) << models->DebugString();
  const pb::Message& model = At(*models, "models", 0);
  EXPECT_EQ(String(model, "name"), "walkrun");
  const int channels = Count(model, "joint_channels");
  EXPECT_EQ(channels, 59);

  auto created = Unary(&messages, "CreateSession",
                       "model: 'walkrun' seed: 7 initial_control { named: 'walk' }");
  ASSERT_NE(created, nullptr);
  const std::string id = String(*created, "session_id");
  ASSERT_FALSE(id.empty()) << created->DebugString();
  {  // Errors reach such a client as status codes.
    BlockingCall call(stub_.get(), "/tdbn.v1.MotionService/CreateSession");
    ASSERT_TRUE(call.ok());
    ASSERT_TRUE(call.Write(*messages.New("tdbn.v1.CreateSessionRequest", "model: 'nope'")));
    ASSERT_TRUE(call.WritesDone());
    EXPECT_EQ(call.Finish().error_code(), grpc::StatusCode::NOT_FOUND);
  }

  {
    BlockingCall call(stub_.get(), "/tdbn.v1.MotionService/StreamMotion");
    ASSERT_TRUE(call.ok());
    const std::string request_type = stream->input_type()->full_name();
    const std::string response_type = stream->output_type()->full_name();
    ASSERT_TRUE(call.Write(*messages.New(
        request_type, "attach { session_id: '" + id + "' pacing: PACING_AS_FAST_AS_READ }")));
    auto response = messages.New(response_type);
    ASSERT_TRUE(call.Read(response.get()));
    ASSERT_TRUE(Has(*response, "attached")) << response->DebugString();
    EXPECT_EQ(Int64(Sub(*response, "attached"), "first_frame"), 0);

    // 60 frames of walking, then a steer to running. The stream runs ahead of its reader by what
    // the connection holds, so the switch comes some frames later; the frames name the control
    // that made them, and every index arrives in order.
    int64_t next = 0, first_run = -1;
    bool steered = false;
    while (next < 20000 && (first_run < 0 || next < first_run + 40) && call.Read(response.get())) {
      if (!Has(*response, "frames")) continue;
      const pb::Message& chunk = Sub(*response, "frames");
      for (int i = 0; i < Count(chunk, "frames"); ++i) {
        const pb::Message& frame = At(chunk, "frames", i);
        ASSERT_EQ(Int64(frame, "index"), next);
        ASSERT_EQ(Count(frame, "joint_angles_deg"), channels);
        const std::string control = String(Sub(frame, "control"), "named");
        if (control == "run" && first_run < 0) first_run = next;
        EXPECT_EQ(control, first_run < 0 ? "walk" : "run") << next;
        ++next;
      }
      if (!steered && next >= 60) {
        ASSERT_TRUE(call.Write(*messages.New(request_type, "set_control { named: 'run' }")));
        steered = true;
      }
    }
    EXPECT_GT(first_run, 60);
    EXPECT_GE(next, first_run + 40);
  }

  auto closed = Unary(&messages, "CloseSession", "session_id: '" + id + "'");
  ASSERT_NE(closed, nullptr);
  EXPECT_GT(Int64(*closed, "frames_generated"), 0);
}

}  // namespace
}  // namespace tdbn::server
