// The real server in-process on 127.0.0.1 (picked port), driven through real gRPC stubs.
#include "server/server.h"

#include <grpcpp/grpcpp.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "core/model/generator.h"
#include "gmock/gmock.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "gtest/gtest.h"
#include "tdbn/v1/motion_service.grpc.pb.h"
#include "tests/common/tcp_proxy.h"
#include "tests/common/test_model.h"

namespace tdbn::server {
namespace {

using ::testing::HasSubstr;
using Stream = grpc::ClientReaderWriter<v1::StreamMotionRequest, v1::StreamMotionResponse>;

std::unique_ptr<TdbnServer> StartServer(ServerOptions options = {}) {
  auto models = std::make_unique<ModelRepository>();
  EXPECT_TRUE(models->Add("walkrun", testing::WalkRunModel()).ok());
  options.listen = "127.0.0.1:0";
  auto server = TdbnServer::Start(std::move(models), options);
  EXPECT_TRUE(server.ok()) << server.status();
  return server.ok() ? *std::move(server) : nullptr;
}

std::unique_ptr<v1::MotionService::Stub> Connect(int port,
                                                 const grpc::ChannelArguments& args = {}) {
  return v1::MotionService::NewStub(grpc::CreateCustomChannel(
      "127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials(), args));
}

void SetDeadline(grpc::ClientContext* ctx, int seconds = 20) {
  ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(seconds));
}

std::string CreateSession(v1::MotionService::Stub* stub, uint64_t seed = 11) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::CreateSessionRequest req;
  req.set_model("walkrun");
  req.set_seed(seed);
  req.mutable_initial_control()->set_named("walk");
  v1::CreateSessionResponse resp;
  grpc::Status s = stub->CreateSession(&ctx, req, &resp);
  EXPECT_TRUE(s.ok()) << s.error_message();
  return resp.session_id();
}

bool Attach(Stream* stream, const std::string& id, v1::Pacing pacing,
            std::optional<int64_t> from = std::nullopt, v1::Attached* attached = nullptr) {
  v1::StreamMotionRequest req;
  req.mutable_attach()->set_session_id(id);
  req.mutable_attach()->set_pacing(pacing);
  if (from) req.mutable_attach()->set_from_frame(*from);
  if (!stream->Write(req)) return false;
  v1::StreamMotionResponse resp;
  if (!stream->Read(&resp) || !resp.has_attached()) return false;
  if (attached) *attached = resp.attached();
  return true;
}

// Reads until `n` frames arrived; acks go to `acks`.
std::vector<v1::Frame> ReadFrames(Stream* stream, int n, std::vector<v1::Ack>* acks = nullptr) {
  std::vector<v1::Frame> out;
  v1::StreamMotionResponse resp;
  while (static_cast<int>(out.size()) < n && stream->Read(&resp)) {
    if (resp.has_ack() && acks) acks->push_back(resp.ack());
    for (const auto& f : resp.frames().frames()) out.push_back(f);
  }
  return out;
}

bool AttachMany(Stream* stream, const std::vector<std::string>& ids, v1::Pacing pacing,
                v1::AttachedMany* attached = nullptr, bool pack_acks = false) {
  v1::StreamMotionRequest req;
  req.mutable_attach_many()->set_pack_acks(pack_acks);
  for (const std::string& id : ids) {
    v1::Attach* a = req.mutable_attach_many()->add_sessions();
    a->set_session_id(id);
    a->set_pacing(pacing);
  }
  if (!stream->Write(req)) return false;
  v1::StreamMotionResponse resp;
  if (!stream->Read(&resp) || !resp.has_attached_many()) return false;
  if (attached) *attached = resp.attached_many();
  return true;
}

void CloseSession(v1::MotionService::Stub* stub, const std::string& id) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::CloseSessionRequest req;
  req.set_session_id(id);
  v1::CloseSessionResponse resp;
  const grpc::Status status = stub->CloseSession(&ctx, req, &resp);
  EXPECT_TRUE(status.ok()) << status.error_message();
}

// Mean absolute frame-to-frame change of a channel over frames [begin, end).
double MeanSpeed(const std::vector<v1::Frame>& frames, int channel, size_t begin, size_t end) {
  double sum = 0;
  for (size_t i = begin + 1; i < end; ++i) {
    sum += std::abs(frames[i].joint_angles_deg(channel) - frames[i - 1].joint_angles_deg(channel));
  }
  return sum / (end - begin - 1);
}

// GetSession's answer, or a default SessionInfo (with a test failure) if the call fails.
v1::SessionInfo SessionState(v1::MotionService::Stub* stub, const std::string& id) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::GetSessionRequest request;
  request.set_session_id(id);
  v1::GetSessionResponse response;
  const grpc::Status status = stub->GetSession(&ctx, request, &response);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return response.session();
}

// The next frame of a session whose AS_FAST_AS_READ reader has stopped reading, once flow
// control has stopped its generation (the frame made stays the same for 50 ms).
int64_t HeldNextFrame(v1::MotionService::Stub* stub, const std::string& id) {
  int64_t last = -1;
  for (int i = 0; i < 500; ++i) {
    const int64_t next = SessionState(stub, id).next_frame();
    if (next == last) return last;
    last = next;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ADD_FAILURE() << "generation never stopped";
  return last;
}

// Waits up to `timeout` until the session has no stream attached (detach is asynchronous:
// OnDone); its state then is in `info`.
bool WaitDetached(v1::MotionService::Stub* stub, const std::string& id, v1::SessionInfo* info,
                  std::chrono::milliseconds timeout = std::chrono::seconds(5)) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  do {
    *info = SessionState(stub, id);
    if (!info->attached()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  } while (std::chrono::steady_clock::now() < deadline);
  return false;
}

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    server_ = StartServer();
    ASSERT_NE(server_, nullptr);
    stub_ = Connect(server_->port());
  }
  std::unique_ptr<TdbnServer> server_;
  std::unique_ptr<v1::MotionService::Stub> stub_;
};

TEST_F(ServerTest, DescribesTheModel) {
  grpc::ClientContext ctx;
  v1::ListModelsResponse list;
  ASSERT_TRUE(stub_->ListModels(&ctx, {}, &list).ok());
  ASSERT_EQ(list.models_size(), 1);
  const v1::ModelInfo& m = list.models(0);
  EXPECT_EQ(m.name(), "walkrun");
  EXPECT_EQ(m.fps(), 40);
  EXPECT_EQ(m.joint_channels_size(), 59);
  EXPECT_EQ(m.body_parts_size(), 5);
  EXPECT_TRUE(m.root_motion());
  ASSERT_EQ(m.controls_size(), 2);
  EXPECT_EQ(m.controls(0).name(), "walk");
  EXPECT_EQ(m.controls(1).name(), "run");
  EXPECT_EQ(m.skeleton().bones(0).name(), "root");
  EXPECT_EQ(m.skeleton().bones(0).parent(), -1);
  // The generation settings sessions get by default: the model's own.
  const model::GeneratorOptions defaults = model::ModelGeneratorOptions(*testing::WalkRunModel());
  EXPECT_EQ(m.generation().feedback_noise(), defaults.feedback_noise);
  EXPECT_EQ(m.generation().feedback_sampling(), defaults.feedback_sampling);
  EXPECT_EQ(m.generation().gibbs_steps(), defaults.gibbs_steps);
  EXPECT_EQ(m.generation().control_prior(), 0);  // clamped, as the paper
  EXPECT_EQ(m.generation().transition_halflife_s(), defaults.transition_halflife_s);
  int total = 0;
  for (const auto& p : m.body_parts()) total += p.channel_indices_size();
  EXPECT_EQ(total, 59);
  grpc::ClientContext ctx2;
  v1::GetModelRequest req;
  req.set_model("nope");
  v1::GetModelResponse resp;
  EXPECT_EQ(stub_->GetModel(&ctx2, req, &resp).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(ServerTest, ControlChangeMidStreamChangesTheMotion) {
  const std::string id = CreateSession(stub_.get());
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_AS_FAST_AS_READ));
  std::vector<v1::Frame> frames = ReadFrames(stream.get(), 200);
  v1::StreamMotionRequest set;
  set.mutable_set_control()->set_named("run");
  set.set_sequence(7);
  ASSERT_TRUE(stream->Write(set));
  // The ack comes after the frames already queued for this fast reader, however many those are.
  std::vector<v1::Ack> acks;
  while (acks.empty() && frames.size() < 100000) {
    std::vector<v1::Frame> more = ReadFrames(stream.get(), 50, &acks);
    ASSERT_FALSE(more.empty()) << "stream ended before the ack";
    frames.insert(frames.end(), more.begin(), more.end());
  }
  ASSERT_EQ(acks.size(), 1u);
  EXPECT_EQ(acks[0].sequence(), 7u);
  const int64_t switch_at = acks[0].applies_from_frame();
  ASSERT_GE(switch_at, 200);
  // AS_FAST_AS_READ frames already in gRPC's flow-control window were generated before the change;
  // read on until 250 frames past the switch.
  const int64_t wanted = switch_at + 251 - static_cast<int64_t>(frames.size());
  if (wanted > 0) {
    std::vector<v1::Frame> rest = ReadFrames(stream.get(), static_cast<int>(wanted));
    frames.insert(frames.end(), rest.begin(), rest.end());
  }
  ASSERT_LT(switch_at + 250, static_cast<int64_t>(frames.size()));
  for (size_t i = 0; i < frames.size(); ++i) {
    ASSERT_EQ(frames[i].index(), static_cast<int64_t>(i));
    EXPECT_EQ(frames[i].control().named(), static_cast<int64_t>(i) < switch_at ? "walk" : "run");
    ASSERT_EQ(frames[i].joint_angles_deg_size(), 59);
    EXPECT_TRUE(frames[i].has_root());
  }
  // Measured on the joint angles: knee and hip move faster when running (shorter cycle, deeper
  // flexion). Walk: the 160 frames before the switch; run: after a 40-frame transition.
  const auto model = testing::WalkRunModel();
  for (const char* name : {"rtibia.rx", "rfemur.rx", "ltibia.rx"}) {
    const int ch = testing::ChannelIndex(*model, name);
    ASSERT_GE(ch, 0) << name;
    const double walk = MeanSpeed(frames, ch, switch_at - 160, switch_at);
    const double run = MeanSpeed(frames, ch, switch_at + 40, switch_at + 200);
    std::printf("%s mean |d angle|/frame: walk %.3f deg, run %.3f deg\n", name, walk, run);
    EXPECT_GT(run, 1.15 * walk) << name;
  }
  ctx.TryCancel();
}

TEST_F(ServerTest, RemoteUpdateControlSteersAnotherConnectionsStream) {
  const std::string id = CreateSession(stub_.get());
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_AS_FAST_AS_READ));
  ReadFrames(stream.get(), 20);
  auto other = Connect(server_->port());  // a separate channel
  grpc::ClientContext uctx;
  v1::UpdateControlRequest up;
  up.set_session_id(id);
  up.mutable_control()->set_gait(1.0f);
  v1::UpdateControlResponse ur;
  ASSERT_TRUE(other->UpdateControl(&uctx, up, &ur).ok());
  // Read past the change, however many frames were queued for this fast reader before it.
  std::vector<v1::Frame> frames;
  while (frames.size() < 100000 &&
         (frames.empty() || frames.back().index() <= ur.applies_from_frame() + 50)) {
    std::vector<v1::Frame> more = ReadFrames(stream.get(), 50);
    ASSERT_FALSE(more.empty()) << "stream ended before the change";
    frames.insert(frames.end(), more.begin(), more.end());
  }
  bool saw_gait = false;
  for (const auto& f : frames) {
    if (f.index() >= ur.applies_from_frame()) {
      ASSERT_EQ(f.control().kind_case(), v1::Control::kGait) << f.index();
      saw_gait = true;
      ASSERT_EQ(f.control_weights_size(), 2);
      EXPECT_EQ(f.control_weights(1).weight(), 1.0f);
    } else {
      EXPECT_EQ(f.control().named(), "walk");
    }
  }
  EXPECT_TRUE(saw_gait);
  grpc::ClientContext gctx;
  v1::GetSessionRequest gr;
  gr.set_session_id(id);
  v1::GetSessionResponse gs;
  ASSERT_TRUE(other->GetSession(&gctx, gr, &gs).ok());
  EXPECT_TRUE(gs.session().attached());
  EXPECT_EQ(gs.session().control().gait(), 1.0f);
  ctx.TryCancel();
}

// A schedule sent before attaching (UpdateControl.at_frame, from another connection) and a change
// scheduled mid-stream (StreamMotionRequest.at_frame) land on their frames exactly, although an
// AS_FAST_AS_READ stream is generated far ahead of its reader; the motion changes with them.
TEST_F(ServerTest, ScheduledChangesLandOnTheirFramesOverTheWire) {
  const std::string id = CreateSession(stub_.get());
  auto other = Connect(server_->port());
  auto update = [&](int64_t at_frame, const char* named, v1::UpdateControlResponse* resp) {
    grpc::ClientContext uctx;
    v1::UpdateControlRequest up;
    up.set_session_id(id);
    up.mutable_control()->set_named(named);
    up.set_at_frame(at_frame);
    return other->UpdateControl(&uctx, up, resp);
  };
  v1::UpdateControlResponse ur;
  ASSERT_TRUE(update(200, "run", &ur).ok());
  EXPECT_EQ(ur.applies_from_frame(), 200);
  grpc::Status bad = update(-5, "run", &ur);
  EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(bad.error_message(), ::testing::HasSubstr("at_frame"));
  grpc::ClientContext gctx;
  v1::GetSessionRequest gr;
  gr.set_session_id(id);
  v1::GetSessionResponse gs;
  ASSERT_TRUE(other->GetSession(&gctx, gr, &gs).ok());
  EXPECT_EQ(gs.session().scheduled_changes(), 1);

  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_AS_FAST_AS_READ));
  std::vector<v1::Frame> frames = ReadFrames(stream.get(), 50);
  // Not reading meanwhile, the stream is held by flow control: frame made + 200 is still ahead.
  const int64_t held = HeldNextFrame(other.get(), id);
  const int64_t back_to_walk = std::max<int64_t>(held + 200, 450);
  EXPECT_EQ(update(held - 1, "walk", &ur).error_code(), grpc::StatusCode::OUT_OF_RANGE);
  v1::StreamMotionRequest set;
  set.mutable_set_control()->set_named("walk");
  set.set_at_frame(back_to_walk);
  set.set_sequence(3);
  ASSERT_TRUE(stream->Write(set));
  std::vector<v1::Ack> acks;
  while (frames.size() < 100000 && (frames.empty() || frames.back().index() < back_to_walk + 60)) {
    std::vector<v1::Frame> more = ReadFrames(stream.get(), 50, &acks);
    ASSERT_FALSE(more.empty()) << "stream ended early";
    frames.insert(frames.end(), more.begin(), more.end());
  }
  ASSERT_EQ(acks.size(), 1u);
  EXPECT_EQ(acks[0].applies_from_frame(), back_to_walk);
  for (size_t i = 0; i < frames.size(); ++i) {
    const int64_t index = frames[i].index();
    ASSERT_EQ(index, static_cast<int64_t>(i));
    EXPECT_EQ(frames[i].control().named(), index >= 200 && index < back_to_walk ? "run" : "walk")
        << index;
  }
  // Measured on the joint angles: the knee moves faster while running.
  const int ch = testing::ChannelIndex(*testing::WalkRunModel(), "rtibia.rx");
  ASSERT_GE(ch, 0);
  const double walk = MeanSpeed(frames, ch, 40, 200);
  const double run = MeanSpeed(frames, ch, 240, 400);
  std::printf("scheduled: mean |d rtibia.rx|/frame walk %.3f deg, run %.3f deg\n", walk, run);
  EXPECT_GT(run, 1.15 * walk);

  // Only changes can be scheduled: a scheduled pause ends the stream, naming the field.
  v1::StreamMotionRequest pause;
  pause.mutable_pause();
  pause.set_at_frame(back_to_walk + 1000);
  ASSERT_TRUE(stream->Write(pause));
  v1::StreamMotionResponse resp;
  while (stream->Read(&resp)) {
  }
  const grpc::Status ended = stream->Finish();
  EXPECT_EQ(ended.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(ended.error_message(), ::testing::HasSubstr("at_frame"));
}

TEST_F(ServerTest, ResentSteeringUnderOneSteeringIdAppliesOnce) {
  const std::string id = CreateSession(stub_.get());
  constexpr uint64_t kSteeringId = 0x5eed5eed;
  constexpr int kDuration = 20;
  v1::StreamMotionRequest attach;
  attach.mutable_attach()->set_session_id(id);
  attach.mutable_attach()->set_pacing(v1::PACING_AS_FAST_AS_READ);
  attach.mutable_attach()->set_steering_id(kSteeringId);
  v1::StreamMotionRequest run;  // sequence 1: run from a frame not yet made (below)
  run.mutable_set_control()->set_named("run");
  run.set_sequence(1);
  v1::StreamMotionRequest perturb;  // sequence 2: the left leg replayed from the next frame
  perturb.mutable_perturb()->set_part(v1::BODY_PART_LEFT_LEG);
  perturb.mutable_perturb()->set_delay_frames(22);
  perturb.mutable_perturb()->set_duration_frames(kDuration);
  perturb.set_sequence(2);

  int64_t run_from = -1, perturbed_from = -1;
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    auto stream = stub_->StreamMotion(&ctx);
    ASSERT_TRUE(stream->Write(attach));
    std::vector<v1::Ack> acks;
    std::vector<v1::Frame> frames = ReadFrames(stream.get(), 50, &acks);
    run_from = HeldNextFrame(stub_.get(), id) + 200;
    run.set_at_frame(run_from);
    ASSERT_TRUE(stream->Write(run));
    ASSERT_TRUE(stream->Write(perturb));
    while (acks.size() < 2 || frames.back().index() < run_from + 10) {
      std::vector<v1::Frame> more = ReadFrames(stream.get(), 1, &acks);
      ASSERT_FALSE(more.empty()) << "stream ended early";
      frames.insert(frames.end(), more.begin(), more.end());
    }
    ASSERT_EQ(acks[1].sequence(), 2u);
    EXPECT_FALSE(acks[0].duplicate());
    EXPECT_FALSE(acks[1].duplicate());
    perturbed_from = acks[1].applies_from_frame();
    ctx.TryCancel();  // the connection breaks; the client did not see (say) the acks
    v1::StreamMotionResponse r;
    while (stream->Read(&r)) {
    }
    stream->Finish();
  }
  v1::SessionInfo info;
  ASSERT_TRUE(WaitDetached(stub_.get(), id, &info));
  const int64_t made = info.next_frame();
  ASSERT_GT(made, run_from);

  // The same series resends both from frame 0: acknowledged as duplicates, applied once.
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    auto stream = stub_->StreamMotion(&ctx);
    v1::StreamMotionRequest resume = attach;
    resume.mutable_attach()->set_from_frame(0);
    ASSERT_TRUE(stream->Write(resume));
    ASSERT_TRUE(stream->Write(run));
    ASSERT_TRUE(stream->Write(perturb));
    std::vector<v1::Ack> acks;
    std::vector<v1::Frame> frames;
    while (frames.size() < 100000 && (acks.size() < 2 || frames.back().index() < made + 60)) {
      std::vector<v1::Frame> more = ReadFrames(stream.get(), 50, &acks);
      ASSERT_FALSE(more.empty()) << "stream ended: " << stream->Finish().error_message();
      frames.insert(frames.end(), more.begin(), more.end());
    }
    ASSERT_EQ(acks.size(), 2u);
    EXPECT_TRUE(acks[0].duplicate());
    EXPECT_EQ(acks[0].applies_from_frame(), run_from);
    EXPECT_TRUE(acks[1].duplicate());
    int64_t first_perturbed = -1, last_perturbed = -1, perturbed = 0;
    for (size_t i = 0; i < frames.size(); ++i) {
      ASSERT_EQ(frames[i].index(), static_cast<int64_t>(i));
      EXPECT_EQ(frames[i].control().named(), frames[i].index() >= run_from ? "run" : "walk") << i;
      if (frames[i].perturbed()) {
        if (first_perturbed < 0) first_perturbed = frames[i].index();
        last_perturbed = frames[i].index();
        ++perturbed;
      }
    }
    // Applied twice, the replay would go on from the second application (after frame `made`).
    EXPECT_EQ(first_perturbed, perturbed_from);
    EXPECT_EQ(perturbed, kDuration);
    EXPECT_EQ(last_perturbed, perturbed_from + kDuration - 1);
    ctx.TryCancel();
    v1::StreamMotionResponse r;
    while (stream->Read(&r)) {
    }
    stream->Finish();
  }
  ASSERT_TRUE(WaitDetached(stub_.get(), id, &info));

  // Without the series the resend is a new request: its frame is made, so it ends the stream.
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  v1::StreamMotionRequest plain = attach;
  plain.mutable_attach()->clear_steering_id();
  ASSERT_TRUE(stream->Write(plain));
  ASSERT_TRUE(stream->Write(run));
  v1::StreamMotionResponse r;
  while (stream->Read(&r)) {
    ASSERT_FALSE(r.has_ack()) << "the resend was applied again";
  }
  const grpc::Status ended = stream->Finish();
  EXPECT_EQ(ended.error_code(), grpc::StatusCode::OUT_OF_RANGE);
  EXPECT_THAT(ended.error_message(), HasSubstr("at_frame"));
}

// A client whose old connection the server has not noticed gone re-attaches on a new one: with
// the old stream's steering_id it takes the session over; anyone else is refused.
TEST_F(ServerTest, AttachWithTheAttachedStreamsSteeringIdReplacesIt) {
  const std::string id = CreateSession(stub_.get());
  auto attach_request = [&](uint64_t steering_id, std::optional<int64_t> from) {
    v1::StreamMotionRequest req;
    req.mutable_attach()->set_session_id(id);
    req.mutable_attach()->set_pacing(v1::PACING_AS_FAST_AS_READ);
    req.mutable_attach()->set_steering_id(steering_id);
    if (from) req.mutable_attach()->set_from_frame(*from);
    return req;
  };
  grpc::ClientContext old_ctx;
  SetDeadline(&old_ctx);
  auto old_stream = stub_->StreamMotion(&old_ctx);
  ASSERT_TRUE(old_stream->Write(attach_request(77, std::nullopt)));
  const std::vector<v1::Frame> first = ReadFrames(old_stream.get(), 40);
  ASSERT_GE(first.size(), 40u);

  for (uint64_t other : {uint64_t{0}, uint64_t{78}}) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    auto stream = stub_->StreamMotion(&ctx);
    ASSERT_TRUE(stream->Write(attach_request(other, std::nullopt)));
    v1::StreamMotionResponse r;
    EXPECT_FALSE(stream->Read(&r));
    const grpc::Status refused = stream->Finish();
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << other;
    EXPECT_THAT(refused.error_message(), HasSubstr("steering_id"));
  }

  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  ASSERT_TRUE(stream->Write(attach_request(77, 40)));
  v1::StreamMotionResponse r;
  ASSERT_TRUE(stream->Read(&r));
  ASSERT_TRUE(r.has_attached());
  EXPECT_EQ(r.attached().first_frame(), 40);
  const std::vector<v1::Frame> resumed = ReadFrames(stream.get(), 100);
  ASSERT_GE(resumed.size(), 100u);
  for (size_t i = 0; i < resumed.size(); ++i) {
    ASSERT_EQ(resumed[i].index(), static_cast<int64_t>(40 + i));
  }
  // The replaced stream ends, saying why.
  while (old_stream->Read(&r)) {
  }
  const grpc::Status replaced = old_stream->Finish();
  EXPECT_EQ(replaced.error_code(), grpc::StatusCode::ABORTED);
  EXPECT_THAT(replaced.error_message(), HasSubstr("steering_id"));
  ctx.TryCancel();
}

// The network path to a paused stream's client dies silently: nothing is written to it, so only
// keepalive can tell, and the session is detached (resumable, idle-evictable) within seconds,
// also after the pause has lasted several pings.
TEST(ServerKeepaliveTest, APausedStreamWhoseNetworkWentSilentIsDetached) {
  ServerOptions options;
  options.keepalive_time = absl::Seconds(1);
  options.keepalive_timeout = absl::Seconds(1);
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  auto direct = Connect(server->port());
  testing::TcpProxy proxy(server->port());
  auto through_proxy = Connect(proxy.port());
  const std::string id = CreateSession(direct.get());
  grpc::ClientContext ctx;
  SetDeadline(&ctx, 60);
  auto stream = through_proxy->StreamMotion(&ctx);
  ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_REALTIME));
  v1::StreamMotionRequest pause;
  pause.mutable_pause();
  pause.set_sequence(1);
  ASSERT_TRUE(stream->Write(pause));
  v1::StreamMotionResponse response;
  do {
    ASSERT_TRUE(stream->Read(&response));
  } while (!response.has_ack());
  // Paused for a while first: every ping is answered, and the pings go on without data.
  std::this_thread::sleep_for(std::chrono::milliseconds(3500));
  EXPECT_TRUE(SessionState(direct.get(), id).attached());
  proxy.BlackholeAll();
  const auto silent = std::chrono::steady_clock::now();
  v1::SessionInfo info;
  const bool detached = WaitDetached(direct.get(), id, &info, std::chrono::seconds(20));
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - silent).count();
  std::printf("keepalive: detached %.1f s after the path went silent\n", seconds);
  EXPECT_TRUE(detached);
  EXPECT_LT(seconds, 10);
  // The client comes back on another path and resumes its paused session.
  grpc::ClientContext again;
  SetDeadline(&again);
  auto resumed = direct->StreamMotion(&again);
  ASSERT_TRUE(Attach(resumed.get(), id, v1::PACING_AS_FAST_AS_READ));
  again.TryCancel();
  ctx.TryCancel();
}

TEST_F(ServerTest, DisconnectAndResumeFromFrameNWithoutGapOrRepeat) {
  const std::string id = CreateSession(stub_.get());
  std::vector<v1::Frame> first;
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    auto stream = stub_->StreamMotion(&ctx);
    // REALTIME, as a game client streams: generation stays within the retained window of what
    // the client read. (AS_FAST_AS_READ may run as far ahead as gRPC's flow-control window.)
    ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_REALTIME));
    first = ReadFrames(stream.get(), 30);
    ctx.TryCancel();  // the client vanishes mid-stream
    v1::StreamMotionResponse r;
    while (stream->Read(&r)) {
    }
    stream->Finish();
  }
  ASSERT_GE(first.size(), 30u);
  first.resize(30);  // what the client got before it vanished (the rest of the chunk was lost)
  v1::SessionInfo info;
  ASSERT_TRUE(WaitDetached(stub_.get(), id, &info));
  ASSERT_LE(info.retained_from(), 20);
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  v1::Attached attached;
  ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_AS_FAST_AS_READ, 20, &attached));
  EXPECT_EQ(attached.first_frame(), 20);
  std::vector<v1::Frame> resumed = ReadFrames(stream.get(), 100);
  ASSERT_GE(resumed.size(), 100u);
  for (size_t i = 0; i < resumed.size(); ++i) {
    ASSERT_EQ(resumed[i].index(), static_cast<int64_t>(20 + i));
  }
  for (int i = 20; i < 30; ++i) {
    EXPECT_EQ(resumed[i - 20].joint_angles_deg(10), first[i].joint_angles_deg(10)) << i;
  }
  ctx.TryCancel();
}

TEST_F(ServerTest, ErrorCodes) {
  const std::string id = CreateSession(stub_.get());
  {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_model("missing");
    v1::CreateSessionResponse resp;
    EXPECT_EQ(stub_->CreateSession(&ctx, req, &resp).error_code(), grpc::StatusCode::NOT_FOUND);
  }
  {
    grpc::ClientContext ctx;
    v1::GetSessionRequest req;
    req.set_session_id("nope");
    v1::GetSessionResponse resp;
    EXPECT_EQ(stub_->GetSession(&ctx, req, &resp).error_code(), grpc::StatusCode::NOT_FOUND);
  }
  {
    grpc::ClientContext ctx;
    v1::UpdateControlRequest req;
    req.set_session_id(id);
    req.mutable_control()->set_gait(2.0f);
    v1::UpdateControlResponse resp;
    grpc::Status s = stub_->UpdateControl(&ctx, req, &resp);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(s.error_message(), HasSubstr("control.gait"));
  }
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_REALTIME));
  {
    grpc::ClientContext ctx2;
    SetDeadline(&ctx2);
    auto second = stub_->StreamMotion(&ctx2);
    EXPECT_FALSE(Attach(second.get(), id, v1::PACING_REALTIME));
    EXPECT_EQ(second->Finish().error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  }
  {
    grpc::ClientContext ctx3;
    SetDeadline(&ctx3);
    auto third = stub_->StreamMotion(&ctx3);
    EXPECT_FALSE(Attach(third.get(), "no-such-session", v1::PACING_REALTIME));
    EXPECT_EQ(third->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
  }
  {
    const std::string id2 = CreateSession(stub_.get());
    grpc::ClientContext ctx4;
    SetDeadline(&ctx4);
    auto fourth = stub_->StreamMotion(&ctx4);
    EXPECT_FALSE(Attach(fourth.get(), id2, v1::PACING_REALTIME, 5));  // nothing generated yet
    EXPECT_EQ(fourth->Finish().error_code(), grpc::StatusCode::OUT_OF_RANGE);
  }
  // A bad control mid-stream ends that stream with INVALID_ARGUMENT naming the field.
  v1::StreamMotionRequest bad;
  bad.mutable_set_control()->set_named("fly");
  ASSERT_TRUE(stream->Write(bad));
  v1::StreamMotionResponse r;
  while (stream->Read(&r)) {
  }
  grpc::Status s = stream->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("set_control.named"));
}

TEST_F(ServerTest, RealtimePacingDeliversFramesAtTheModelRate) {
  const std::string id = CreateSession(stub_.get());
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_REALTIME));
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<v1::Frame> frames = ReadFrames(stream.get(), 41);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(frames.size(), 41u);
  std::printf("41 realtime frames in %.3f s (ideal 1.000)\n", seconds);
  EXPECT_GT(seconds, 0.95);
  EXPECT_LT(seconds, 1.3);
  EXPECT_EQ(frames[40].timestamp_ns(), 1000000000);
  grpc::ClientContext sctx;
  v1::GetStatsResponse stats;
  ASSERT_TRUE(stub_->GetStats(&sctx, {}, &stats).ok());
  EXPECT_EQ(stats.attached_sessions(), 1);
  ASSERT_EQ(stats.streams_size(), 1);
  EXPECT_GE(stats.streams(0).frames_sent(), 41);
  EXPECT_GE(stats.frames_sent(), 41);
  ctx.TryCancel();
}

// Two sessions with the same seed produce the same frames; perturbing one's left leg mid-stream
// (the paper's leg experiment, over the wire) changes its left leg from the acknowledged frame on,
// and nothing before it.
TEST_F(ServerTest, PerturbMidStreamMovesTheLeftLegFromTheAcknowledgedFrame) {
  const std::string perturbed_id = CreateSession(stub_.get(), 23);
  const std::string twin_id = CreateSession(stub_.get(), 23);
  grpc::ClientContext ctx, twin_ctx;
  SetDeadline(&ctx);
  SetDeadline(&twin_ctx);
  auto stream = stub_->StreamMotion(&ctx);
  auto twin = stub_->StreamMotion(&twin_ctx);
  ASSERT_TRUE(Attach(stream.get(), perturbed_id, v1::PACING_AS_FAST_AS_READ));
  ASSERT_TRUE(Attach(twin.get(), twin_id, v1::PACING_AS_FAST_AS_READ));
  std::vector<v1::Frame> frames = ReadFrames(stream.get(), 100);

  constexpr int kDuration = 20;
  v1::StreamMotionRequest perturb;
  perturb.mutable_perturb()->set_part(v1::BODY_PART_LEFT_LEG);
  perturb.mutable_perturb()->set_delay_frames(22);  // about half a walking cycle
  perturb.mutable_perturb()->set_duration_frames(kDuration);
  perturb.set_sequence(3);
  ASSERT_TRUE(stream->Write(perturb));
  std::vector<v1::Ack> acks;
  std::vector<v1::Frame> more = ReadFrames(stream.get(), 1, &acks);
  frames.insert(frames.end(), more.begin(), more.end());
  while (acks.empty()) {
    more = ReadFrames(stream.get(), 1, &acks);
    ASSERT_FALSE(more.empty()) << "stream ended before the ack";
    frames.insert(frames.end(), more.begin(), more.end());
  }
  ASSERT_EQ(acks[0].sequence(), 3u);
  const int64_t from = acks[0].applies_from_frame();
  ASSERT_GE(from, 100);
  const int64_t end = from + kDuration;
  const int64_t wanted = end + 1 - static_cast<int64_t>(frames.size());
  if (wanted > 0) {
    more = ReadFrames(stream.get(), static_cast<int>(wanted));
    frames.insert(frames.end(), more.begin(), more.end());
  }
  ASSERT_GE(static_cast<int64_t>(frames.size()), end);
  const std::vector<v1::Frame> twin_frames = ReadFrames(twin.get(), static_cast<int>(end));
  ASSERT_GE(static_cast<int64_t>(twin_frames.size()), end);  // whole chunks: may read past

  const auto model = testing::WalkRunModel();
  std::vector<int> leg;  // the left leg's joint channels (its features below the root-motion ones)
  for (int f : model->layout.part_features[static_cast<int>(data::BodyPart::kLeftLeg)]) {
    if (f < model->layout.num_joint_channels()) leg.push_back(f);
  }
  ASSERT_FALSE(leg.empty());
  for (int64_t i = 0; i < from; ++i) {
    ASSERT_EQ(frames[i].index(), i);
    for (int ch = 0; ch < 59; ++ch) {
      ASSERT_EQ(frames[i].joint_angles_deg(ch), twin_frames[i].joint_angles_deg(ch))
          << "frame " << i << " channel " << ch << " differs before the perturbation";
    }
  }
  double first_frame_change = 0, largest_leg_change = 0;
  for (int ch : leg) {
    first_frame_change = std::max<double>(
        first_frame_change,
        std::abs(frames[from].joint_angles_deg(ch) - twin_frames[from].joint_angles_deg(ch)));
  }
  for (int64_t i = from; i < end; ++i) {
    for (int ch : leg) {
      largest_leg_change = std::max<double>(
          largest_leg_change,
          std::abs(frames[i].joint_angles_deg(ch) - twin_frames[i].joint_angles_deg(ch)));
    }
  }
  std::printf(
      "left leg against the unperturbed twin: %.2f deg at the acknowledged frame, %.2f deg "
      "at most during the replay\n",
      first_frame_change, largest_leg_change);
  EXPECT_GT(first_frame_change, 1.0);  // the change applies from the acknowledged frame itself
  EXPECT_GT(largest_leg_change, 5.0);
  ctx.TryCancel();
  twin_ctx.TryCancel();
}

TEST(ServerLimitsTest, SessionLimitAndIdleEviction) {
  ServerOptions options;
  options.max_sessions = 2;
  options.idle_ttl = absl::Milliseconds(300);
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  auto stub = Connect(server->port());
  const std::string a = CreateSession(stub.get());
  CreateSession(stub.get());
  {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    req.set_model("walkrun");
    v1::CreateSessionResponse resp;
    EXPECT_EQ(stub->CreateSession(&ctx, req, &resp).error_code(),
              grpc::StatusCode::RESOURCE_EXHAUSTED);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  grpc::ClientContext ctx;
  v1::GetSessionRequest req;
  req.set_session_id(a);
  v1::GetSessionResponse resp;
  EXPECT_EQ(stub->GetSession(&ctx, req, &resp).error_code(), grpc::StatusCode::NOT_FOUND);
  grpc::ClientContext sctx;
  v1::GetStatsResponse stats;
  ASSERT_TRUE(stub->GetStats(&sctx, {}, &stats).ok());
  EXPECT_EQ(stats.sessions(), 0);
  EXPECT_EQ(stats.sessions_evicted(), 2);
  CreateSession(stub.get());  // room again
}

TEST(ServerShutdownTest, OpenStreamsEndWithUnavailable) {
  auto server = StartServer();
  ASSERT_NE(server, nullptr);
  auto stub = Connect(server->port());
  const std::string id = CreateSession(stub.get());
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub->StreamMotion(&ctx);
  ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_REALTIME));
  ReadFrames(stream.get(), 3);
  // And an attach_many stream: it ends UNAVAILABLE too (worth retrying), not as a stream whose
  // sessions all ended.
  const std::string id2 = CreateSession(stub.get(), 2), id3 = CreateSession(stub.get(), 3);
  grpc::ClientContext many_ctx;
  SetDeadline(&many_ctx);
  auto many = stub->StreamMotion(&many_ctx);
  ASSERT_TRUE(AttachMany(many.get(), {id2, id3}, v1::PACING_REALTIME));
  v1::StreamMotionResponse r;
  const auto t0 = std::chrono::steady_clock::now();
  std::thread stopper([&] { server->Shutdown(absl::Seconds(5)); });
  while (stream->Read(&r)) {
  }
  grpc::Status s = stream->Finish();
  while (many->Read(&r)) {
  }
  const grpc::Status many_status = many->Finish();
  stopper.join();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_THAT(s.error_message(), HasSubstr("server shutting down"));
  EXPECT_EQ(many_status.error_code(), grpc::StatusCode::UNAVAILABLE) << many_status.error_message();
  EXPECT_THAT(many_status.error_message(), HasSubstr("server shutting down"));
  EXPECT_LT(seconds, 5.5);
  std::printf("shutdown with an open stream took %.3f s\n", seconds);
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(ServerSecurityTest, TlsAndBearerToken) {
  if (std::system("openssl version > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "openssl not found: cannot generate a test certificate";
  }
  const std::string dir = ::testing::TempDir() + "/tdbn_tls_" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  const std::string cmd =
      "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost "
      "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " +
      dir + "/key.pem -out " + dir + "/cert.pem > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  ServerOptions options;
  options.tls_cert_pem = ReadAll(dir + "/cert.pem");
  options.tls_key_pem = ReadAll(dir + "/key.pem");
  options.auth_token = "s3cret";
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = options.tls_cert_pem;
  grpc::ChannelArguments args;
  args.SetSslTargetNameOverride("localhost");
  auto channel = grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(server->port()),
                                           grpc::SslCredentials(ssl), args);
  auto stub = v1::MotionService::NewStub(channel);
  {
    grpc::ClientContext ctx;
    v1::ListModelsResponse resp;
    EXPECT_EQ(stub->ListModels(&ctx, {}, &resp).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", "Bearer wrong");
    v1::ListModelsResponse resp;
    EXPECT_EQ(stub->ListModels(&ctx, {}, &resp).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    auto stream = stub->StreamMotion(&ctx);
    v1::StreamMotionResponse r;
    EXPECT_FALSE(stream->Read(&r));
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", "Bearer s3cret");
    v1::ListModelsResponse resp;
    ASSERT_TRUE(stub->ListModels(&ctx, {}, &resp).ok());
    EXPECT_EQ(resp.models_size(), 1);
  }
  // The scheme is case-insensitive (RFC 7235), the token is not, and another scheme is refused.
  for (const char* value : {"bearer s3cret", "BEARER s3cret"}) {
    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", value);
    v1::ListModelsResponse resp;
    EXPECT_TRUE(stub->ListModels(&ctx, {}, &resp).ok()) << value;
  }
  for (const char* value : {"Bearer S3CRET", "Basic s3cret", "Bearer", "s3cret"}) {
    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", value);
    v1::ListModelsResponse resp;
    EXPECT_EQ(stub->ListModels(&ctx, {}, &resp).error_code(), grpc::StatusCode::UNAUTHENTICATED)
        << value;
  }
  {  // Health checks need no token.
    auto health = grpc::health::v1::Health::NewStub(channel);
    grpc::ClientContext ctx;
    grpc::health::v1::HealthCheckRequest req;
    grpc::health::v1::HealthCheckResponse resp;
    ASSERT_TRUE(health->Check(&ctx, req, &resp).ok());
    EXPECT_EQ(resp.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  }
  {  // Plaintext to a TLS port fails.
    auto plain = Connect(server->port());
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 2);
    v1::ListModelsResponse resp;
    EXPECT_FALSE(plain->ListModels(&ctx, {}, &resp).ok());
  }
  std::filesystem::remove_all(dir);
}

// ---- attach_many: several sessions on one stream ----------------------------------------------

// Detach is asynchronous (the stream's OnDone): waits until `id` is no longer attached.
bool WaitDetached(v1::MotionService::Stub* stub, const std::string& id) {
  for (int i = 0; i < 500; ++i) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    v1::GetSessionRequest req;
    req.set_session_id(id);
    v1::GetSessionResponse resp;
    if (stub->GetSession(&ctx, req, &resp).ok() && !resp.session().attached()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

// Three new sessions (seeds 1, 2, 3, ids to `session_ids`) attached AS_FAST_AS_READ on one new
// call of `ctx`; null if the attach failed.
std::unique_ptr<Stream> AttachThreeAsFast(v1::MotionService::Stub* stub, grpc::ClientContext* ctx,
                                          std::vector<std::string>* session_ids = nullptr) {
  const std::vector<std::string> ids = {CreateSession(stub, 1), CreateSession(stub, 2),
                                        CreateSession(stub, 3)};
  if (session_ids) *session_ids = ids;
  SetDeadline(ctx);
  auto stream = stub->StreamMotion(ctx);
  if (!AttachMany(stream.get(), ids, v1::PACING_AS_FAST_AS_READ)) return nullptr;
  return stream;
}

TEST_F(ServerTest, AttachManyStreamsEverySessionAndOneMessageCarriesATickOfAll) {
  const std::vector<std::string> ids = {
      CreateSession(stub_.get(), 1), CreateSession(stub_.get(), 2), CreateSession(stub_.get(), 3)};
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  v1::AttachedMany attached;
  ASSERT_TRUE(AttachMany(stream.get(), ids, v1::PACING_REALTIME, &attached));
  ASSERT_EQ(attached.sessions_size(), 3);
  const int64_t wall_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                              std::chrono::system_clock::now().time_since_epoch())
                              .count();
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(attached.sessions(i).session().session_id(), ids[i]);
    EXPECT_EQ(attached.sessions(i).first_frame(), 0);
    // Attached together: one schedule, due about now on this (the server's) clock.
    EXPECT_EQ(attached.sessions(i).first_frame_due_unix_ns(),
              attached.sessions(0).first_frame_due_unix_ns());
    EXPECT_NEAR(attached.sessions(i).first_frame_due_unix_ns(), wall_ns, 2e9);
  }
  // 40 frames per session (1 s): contiguous per slot; the sessions were attached together, so
  // most messages carry a frame of each of the three.
  std::vector<std::vector<v1::Frame>> frames(3);
  int messages = 0, messages_with_all = 0;
  v1::StreamMotionResponse resp;
  while (std::min({frames[0].size(), frames[1].size(), frames[2].size()}) < 40 &&
         stream->Read(&resp)) {
    ASSERT_TRUE(resp.has_session_frames()) << resp.ShortDebugString().substr(0, 200);
    ++messages;
    messages_with_all += resp.session_frames().chunks_size() == 3;
    for (const v1::SlotChunk& chunk : resp.session_frames().chunks()) {
      ASSERT_LT(chunk.slot(), 3u);
      for (const v1::Frame& f : chunk.chunk().frames()) frames[chunk.slot()].push_back(f);
    }
  }
  for (int i = 0; i < 3; ++i) {
    ASSERT_GE(frames[i].size(), 40u) << i;
    for (size_t t = 0; t < frames[i].size(); ++t) ASSERT_EQ(frames[i][t].index(), t) << i;
  }
  EXPECT_GE(messages_with_all, messages * 3 / 4) << messages_with_all << " of " << messages;
  // Different seeds, different motion.
  EXPECT_NE(frames[0][20].joint_angles_deg(0), frames[1][20].joint_angles_deg(0));
  ctx.TryCancel();
}

// AS_FAST_AS_READ sessions of one call are dealt to different pacing loops (ShardFor): each slot
// still gets every frame once, in order, and the stream carries them all.
TEST_F(ServerTest, AttachManyAsFastFromSeveralLoopsKeepsEverySlotContiguous) {
  grpc::ClientContext ctx;
  auto stream = AttachThreeAsFast(stub_.get(), &ctx);
  ASSERT_NE(stream, nullptr);
  std::vector<int64_t> next(3, 0);
  v1::StreamMotionResponse resp;
  while (*std::min_element(next.begin(), next.end()) < 500 && stream->Read(&resp)) {
    for (const v1::SlotChunk& chunk : resp.session_frames().chunks()) {
      ASSERT_LT(chunk.slot(), 3u);
      for (const v1::Frame& f : chunk.chunk().frames()) {
        ASSERT_EQ(f.index(), next[chunk.slot()]++) << "slot " << chunk.slot();
      }
    }
  }
  EXPECT_GE(*std::min_element(next.begin(), next.end()), 500);
  ctx.TryCancel();
}

TEST_F(ServerTest, AttachManySteersOneSlotAndAcksIt) {
  const std::vector<std::string> ids = {CreateSession(stub_.get(), 1),
                                        CreateSession(stub_.get(), 2)};
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  v1::AttachedMany attached;
  ASSERT_TRUE(AttachMany(stream.get(), ids, v1::PACING_AS_FAST_AS_READ, &attached));
  EXPECT_EQ(attached.sessions(1).first_frame_due_unix_ns(), 0) << "no schedule when not REALTIME";
  v1::StreamMotionRequest steer;
  steer.set_slot(1);
  steer.set_sequence(7);
  steer.mutable_set_control()->set_named("run");
  ASSERT_TRUE(stream->Write(steer));
  // Read until both the ack and slot 1's first changed frame have come (in either order: the
  // frame may be generated and sent before the ack is); slot 0 keeps walking.
  std::optional<v1::Ack> ack;
  int64_t slot1_run_from = -1;
  bool slot0_ran = false;
  v1::StreamMotionResponse resp;
  while ((slot1_run_from < 0 || !ack) && stream->Read(&resp)) {
    if (resp.has_ack()) ack = resp.ack();
    for (const v1::SlotChunk& chunk : resp.session_frames().chunks()) {
      for (const v1::Frame& f : chunk.chunk().frames()) {
        if (f.control().named() != "run") continue;
        if (chunk.slot() == 0) slot0_ran = true;
        if (chunk.slot() == 1 && slot1_run_from < 0) slot1_run_from = f.index();
      }
    }
  }
  ASSERT_TRUE(ack.has_value());
  EXPECT_EQ(ack->sequence(), 7u);
  EXPECT_EQ(ack->slot(), 1u);
  EXPECT_EQ(slot1_run_from, ack->applies_from_frame());
  EXPECT_FALSE(slot0_ran);
  // A slot beyond the stream ends it with INVALID_ARGUMENT naming the field.
  steer.set_slot(2);
  ASSERT_TRUE(stream->Write(steer));
  while (stream->Read(&resp)) {
  }
  grpc::Status s = stream->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("slot"));
}

// steer_many: each request applies as if sent alone (its slot, its ack); the first that fails
// ends the stream naming it, and those before it stay applied.
TEST_F(ServerTest, SteerManyAppliesEachRequestAndNamesTheOneThatFails) {
  grpc::ClientContext ctx;
  std::vector<std::string> ids;
  auto stream = AttachThreeAsFast(stub_.get(), &ctx, &ids);
  ASSERT_NE(stream, nullptr);
  v1::StreamMotionRequest steer;
  for (uint32_t slot : {0u, 2u}) {
    v1::StreamMotionRequest* r = steer.mutable_steer_many()->add_requests();
    r->set_slot(slot);
    r->set_sequence(10 + slot);
    r->mutable_set_control()->set_named("run");
  }
  ASSERT_TRUE(stream->Write(steer));
  std::map<uint32_t, v1::Ack> acks;  // by slot
  std::map<uint32_t, int64_t> run_from;
  bool slot1_ran = false;
  v1::StreamMotionResponse resp;
  while ((acks.size() < 2 || run_from.size() < 2) && stream->Read(&resp)) {
    if (resp.has_ack()) acks[resp.ack().slot()] = resp.ack();
    for (const v1::SlotChunk& chunk : resp.session_frames().chunks()) {
      for (const v1::Frame& f : chunk.chunk().frames()) {
        if (f.control().named() != "run") continue;
        if (chunk.slot() == 1) slot1_ran = true;
        run_from.emplace(chunk.slot(), f.index());
      }
    }
  }
  ASSERT_EQ(acks.size(), 2u);
  for (uint32_t slot : {0u, 2u}) {
    EXPECT_EQ(acks[slot].sequence(), 10 + slot);
    EXPECT_EQ(run_from[slot], acks[slot].applies_from_frame()) << slot;
  }
  EXPECT_FALSE(slot1_ran);
  // Slot 1 to run, then an unknown control for slot 0: the stream ends naming the second request,
  // after the first one's ack (it was applied).
  steer.Clear();
  v1::StreamMotionRequest* first = steer.mutable_steer_many()->add_requests();
  first->set_slot(1);
  first->set_sequence(20);
  first->mutable_set_control()->set_named("run");
  v1::StreamMotionRequest* second = steer.mutable_steer_many()->add_requests();
  second->set_sequence(21);
  second->mutable_set_control()->set_named("fly");
  ASSERT_TRUE(stream->Write(steer));
  std::vector<uint64_t> last_acks;
  while (stream->Read(&resp)) {
    if (resp.has_ack()) last_acks.push_back(resp.ack().sequence());
  }
  EXPECT_THAT(last_acks, ::testing::ElementsAre(20u));
  const grpc::Status s = stream->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr("steer_many.requests[1].set_control.named"));
  grpc::ClientContext get_ctx;
  SetDeadline(&get_ctx);
  v1::GetSessionRequest get;
  get.set_session_id(ids[1]);
  v1::GetSessionResponse got;
  ASSERT_TRUE(stub_->GetSession(&get_ctx, get, &got).ok());
  EXPECT_EQ(got.session().control().named(), "run") << "the request before the bad one applied";
}

// AttachMany.pack_acks: the acks of a burst of steering share messages (ack_many), in order, and
// no single `ack` is sent.
TEST_F(ServerTest, PackedAcksShareMessagesInOrder) {
  const std::vector<std::string> ids = {
      CreateSession(stub_.get(), 1), CreateSession(stub_.get(), 2), CreateSession(stub_.get(), 3)};
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  v1::StreamMotionRequest attach;
  attach.mutable_attach_many()->set_pack_acks(true);
  for (const std::string& id : ids) {
    v1::Attach* a = attach.mutable_attach_many()->add_sessions();
    a->set_session_id(id);
    a->set_pacing(v1::PACING_REALTIME);
  }
  ASSERT_TRUE(stream->Write(attach));
  constexpr int kSteering = 300;
  v1::StreamMotionRequest steer;
  for (int i = 0; i < kSteering; ++i) {
    v1::StreamMotionRequest* r = steer.mutable_steer_many()->add_requests();
    r->set_slot(i % 3);
    r->set_sequence(i / 3 + 1);
    r->mutable_set_control()->set_named(i % 2 ? "run" : "walk");
  }
  ASSERT_TRUE(stream->Write(steer));
  std::vector<std::vector<uint64_t>> sequences(3);
  int acks = 0, ack_messages = 0, single_acks = 0;
  v1::StreamMotionResponse resp;
  while (acks < kSteering && stream->Read(&resp)) {
    if (resp.has_ack()) ++single_acks;
    if (!resp.has_ack_many()) continue;
    ++ack_messages;
    for (const v1::Ack& ack : resp.ack_many().acks()) {
      ASSERT_LT(ack.slot(), 3u);
      sequences[ack.slot()].push_back(ack.sequence());
      ++acks;
    }
  }
  EXPECT_EQ(acks, kSteering);
  EXPECT_EQ(single_acks, 0);
  EXPECT_LE(ack_messages, 3);
  for (int slot = 0; slot < 3; ++slot) {
    ASSERT_EQ(sequences[slot].size(), static_cast<size_t>(kSteering / 3)) << slot;
    for (size_t i = 0; i < sequences[slot].size(); ++i) {
      EXPECT_EQ(sequences[slot][i], i + 1) << slot;
    }
  }
  ctx.TryCancel();
}

TEST_F(ServerTest, AttachManyIsAllOrNothing) {
  const std::string a = CreateSession(stub_.get(), 1), b = CreateSession(stub_.get(), 2);
  struct Case {
    std::vector<std::string> ids;
    grpc::StatusCode code;
    const char* field;
  };
  for (const Case& c :
       {Case{{a, "no-such-session"}, grpc::StatusCode::NOT_FOUND, ""},
        Case{{a, b, a}, grpc::StatusCode::INVALID_ARGUMENT, "attach_many.sessions[2].session_id"},
        Case{{a, ""}, grpc::StatusCode::INVALID_ARGUMENT, "attach_many.sessions[1].session_id"},
        Case{{}, grpc::StatusCode::INVALID_ARGUMENT, "attach_many.sessions"}}) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    auto stream = stub_->StreamMotion(&ctx);
    EXPECT_FALSE(AttachMany(stream.get(), c.ids, v1::PACING_REALTIME));
    grpc::Status s = stream->Finish();
    EXPECT_EQ(s.error_code(), c.code) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr(c.field));
  }
  // Nothing stayed attached: both sessions attach again, one by one.
  for (const std::string& id : {a, b}) {
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    auto stream = stub_->StreamMotion(&ctx);
    EXPECT_TRUE(Attach(stream.get(), id, v1::PACING_REALTIME)) << id;
    ctx.TryCancel();
    stream->Finish();
    ASSERT_TRUE(WaitDetached(stub_.get(), id));
  }
  // A session streamed elsewhere fails the whole attach_many with FAILED_PRECONDITION.
  grpc::ClientContext holder_ctx;
  SetDeadline(&holder_ctx);
  auto holder = stub_->StreamMotion(&holder_ctx);
  ASSERT_TRUE(Attach(holder.get(), b, v1::PACING_REALTIME));
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  EXPECT_FALSE(AttachMany(stream.get(), {a, b}, v1::PACING_REALTIME));
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  holder_ctx.TryCancel();
  holder->Finish();
}

TEST_F(ServerTest, AttachManyReportsAClosedSessionAndStreamsTheOthers) {
  const std::vector<std::string> ids = {CreateSession(stub_.get(), 1),
                                        CreateSession(stub_.get(), 2)};
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub_->StreamMotion(&ctx);
  ASSERT_TRUE(AttachMany(stream.get(), ids, v1::PACING_REALTIME));
  CloseSession(stub_.get(), ids[0]);
  bool ended = false;
  int slot1_after = 0;
  v1::StreamMotionResponse resp;
  while (slot1_after < 20 && stream->Read(&resp)) {
    if (resp.has_session_ended()) {
      EXPECT_EQ(resp.session_ended().slot(), 0u);
      EXPECT_EQ(resp.session_ended().code(), static_cast<int>(grpc::StatusCode::CANCELLED));
      ended = true;
    }
    for (const v1::SlotChunk& chunk : resp.session_frames().chunks()) {
      if (ended) {
        EXPECT_EQ(chunk.slot(), 1u);
        slot1_after += chunk.chunk().frames_size();
      }
    }
  }
  EXPECT_TRUE(ended);
  EXPECT_GE(slot1_after, 20);
  // Steering the ended slot is ignored (it may have crossed the session_ended): no ack, and the
  // other slot goes on and is acked.
  v1::StreamMotionRequest steer;
  v1::StreamMotionRequest* to_ended = steer.mutable_steer_many()->add_requests();
  to_ended->set_slot(0);
  to_ended->set_sequence(5);
  to_ended->mutable_pause();
  v1::StreamMotionRequest* to_open = steer.mutable_steer_many()->add_requests();
  to_open->set_slot(1);
  to_open->set_sequence(6);
  to_open->mutable_set_control()->set_named("run");
  ASSERT_TRUE(stream->Write(steer));
  std::vector<uint64_t> acked;
  while (acked.empty() && stream->Read(&resp)) {
    if (resp.has_ack()) acked.push_back(resp.ack().sequence());
  }
  EXPECT_THAT(acked, ::testing::ElementsAre(6u));
  // Closing the last session: its session_ended too, then the stream ends OK.
  CloseSession(stub_.get(), ids[1]);
  bool last_ended = false;
  while (stream->Read(&resp)) {
    if (resp.has_ack()) ADD_FAILURE() << "an ack after the steering above";
    if (resp.has_session_ended()) {
      EXPECT_EQ(resp.session_ended().slot(), 1u);
      last_ended = true;
    }
  }
  EXPECT_TRUE(last_ended);
  const grpc::Status s = stream->Finish();
  EXPECT_TRUE(s.ok()) << s.error_code() << " " << s.error_message();
}

// A client that steers faster than it reads: the server stops reading while the acks it owes
// pile up, so flow control holds the client's messages back (server memory stays bounded), and
// once the client reads, every ack arrives, in order.
TEST_F(ServerTest, AStreamThatDoesNotReadItsAcksIsHeldBackByFlowControl) {
  const std::string id = CreateSession(stub_.get());
  grpc::ClientContext ctx;
  SetDeadline(&ctx, 60);
  auto stream = stub_->StreamMotion(&ctx);
  // Packed acks, so that reading them back is quick.
  ASSERT_TRUE(AttachMany(stream.get(), {id}, v1::PACING_REALTIME, nullptr, /*pack_acks=*/true));
  v1::StreamMotionResponse resp;
  // Pauses of a paused session: each costs the server nothing but its ack.
  // ~160 KB each: 200 are ~3x what the sockets and HTTP/2 windows buffer on this machine kind.
  constexpr int kMessages = 200;
  constexpr int kPerMessage = 16384;
  std::atomic<int> written{0};
  std::thread writer([&] {
    v1::StreamMotionRequest steer;
    for (int i = 0; i < kPerMessage; ++i)
      steer.mutable_steer_many()->add_requests()->mutable_pause();
    for (int m = 0; m < kMessages; ++m) {
      for (int i = 0; i < kPerMessage; ++i) {
        steer.mutable_steer_many()->mutable_requests(i)->set_sequence(
            static_cast<uint64_t>(m) * kPerMessage + i + 1);
      }
      if (!stream->Write(steer)) return;
      ++written;
    }
  });
  // Read without a hold (the server reading on, queueing every ack) 290 of 400 were written in
  // these 3 s on a 2-core VM; with it, 65, what the buffers on the way hold.
  std::this_thread::sleep_for(std::chrono::seconds(3));
  const int written_unread = written.load();
  EXPECT_LT(written_unread, kMessages / 2) << "the server read on without writing its acks";
  uint64_t expected = 1;
  const uint64_t total = static_cast<uint64_t>(kMessages) * kPerMessage;
  bool in_order = true;
  while (in_order && expected <= total && stream->Read(&resp)) {
    for (const v1::Ack& ack : resp.ack_many().acks()) {
      in_order = in_order && ack.sequence() == expected;
      ++expected;
    }
  }
  EXPECT_TRUE(in_order) << "near ack " << expected;
  if (!in_order) ctx.TryCancel();  // the writer's next Write fails
  writer.join();
  EXPECT_EQ(written.load(), kMessages);
  EXPECT_EQ(expected - 1, total);
  std::printf("steer_many messages written while the client read nothing: %d of %d\n",
              written_unread, kMessages);
  ctx.TryCancel();
  stream->Finish();
}

// A certificate renewed on disk is served to new connections without a restart
// (--tls_reload_interval); a client that trusts only the old one can no longer connect.
TEST(ServerSecurityTest, RenewedCertificateIsServedWithoutARestart) {
  if (std::system("openssl version > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "openssl not found: cannot generate a test certificate";
  }
  const std::string dir = ::testing::TempDir() + "/tdbn_tls_renew_" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  for (const char* name : {"old", "new"}) {
    const std::string cmd =
        std::string("openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost ") +
        "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " + dir + "/" + name +
        "-key.pem -out " + dir + "/" + name + "-cert.pem > /dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
  }
  const std::string old_cert = ReadAll(dir + "/old-cert.pem"),
                    new_cert = ReadAll(dir + "/new-cert.pem");
  // Installed as a renewal tool does it: each file replaced whole, the key first.
  auto install = [&](const std::string& name) {
    for (const char* part : {"key", "cert"}) {
      std::filesystem::copy_file(dir + "/" + name + "-" + part + ".pem", dir + "/tmp.pem",
                                 std::filesystem::copy_options::overwrite_existing);
      std::filesystem::rename(dir + "/tmp.pem", dir + "/" + part + ".pem");
    }
  };
  install("old");
  ServerOptions options;
  options.tls_cert_pem = ReadAll(dir + "/cert.pem");
  options.tls_key_pem = ReadAll(dir + "/key.pem");
  options.tls_cert_file = dir + "/cert.pem";
  options.tls_key_file = dir + "/key.pem";
  options.tls_reload_interval = absl::Seconds(1);
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  // One call on a new connection that trusts only `root`.
  auto connects_trusting = [&](const std::string& root) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = root;
    grpc::ChannelArguments args;
    args.SetSslTargetNameOverride("localhost");
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);  // never reuse another channel's connection
    auto stub = v1::MotionService::NewStub(grpc::CreateCustomChannel(
        "127.0.0.1:" + std::to_string(server->port()), grpc::SslCredentials(ssl), args));
    grpc::ClientContext ctx;
    SetDeadline(&ctx, 5);
    v1::ListModelsResponse resp;
    return stub->ListModels(&ctx, {}, &resp).ok();
  };
  EXPECT_TRUE(connects_trusting(old_cert));
  EXPECT_FALSE(connects_trusting(new_cert));
  install("new");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  bool renewed = false;
  while (!(renewed = connects_trusting(new_cert)) && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  EXPECT_TRUE(renewed) << "the renewed certificate was not served within 15 s";
  EXPECT_FALSE(connects_trusting(old_cert));
  std::filesystem::remove_all(dir);
}

// Options out of range are refused before anything listens, naming the option.
TEST(ServerOptionsTest, OutOfRangeOptionsAreInvalidArgumentNamingThem) {
  struct Case {
    const char* name;
    void (*edit)(ServerOptions*);
  };
  const Case cases[] = {
      {"max_sessions", [](ServerOptions* o) { o->max_sessions = 0; }},
      {"max_frames_per_chunk", [](ServerOptions* o) { o->max_frames_per_chunk = 4097; }},
      {"retained_frames", [](ServerOptions* o) { o->retained_frames = 0; }},
      {"retained_frames", [](ServerOptions* o) { o->retained_frames = 65537; }},
      {"resume_window_frames", [](ServerOptions* o) { o->resume_window_frames = -1; }},
      {"resume_window_frames", [](ServerOptions* o) { o->resume_window_frames = (1 << 22) + 1; }},
      {"step_threads", [](ServerOptions* o) { o->step_threads = -1; }},
      {"step_threads", [](ServerOptions* o) { o->step_threads = 257; }},
      {"fast_loops", [](ServerOptions* o) { o->fast_loops = -1; }},
      {"fast_loops", [](ServerOptions* o) { o->fast_loops = 65; }},
      {"realtime_lead", [](ServerOptions* o) { o->realtime_lead = absl::Milliseconds(-1); }},
      {"realtime_lead", [](ServerOptions* o) { o->realtime_lead = absl::Milliseconds(21); }},
      // Not = "x": GCC 12's -Wrestrict misfires on that assignment in this test at -O3.
      {"tls_cert", [](ServerOptions* o) { o->tls_cert_pem = std::string(1, 'x'); }},
      {"tls_reload_interval", [](ServerOptions* o) { o->tls_reload_interval = absl::Seconds(2); }},
      {"tls_reload_interval",
       [](ServerOptions* o) { o->tls_reload_interval = absl::Milliseconds(500); }},
      {"tls_reload_interval", [](ServerOptions* o) { o->tls_reload_interval = absl::Hours(25); }},
      {"keepalive_time", [](ServerOptions* o) { o->keepalive_time = absl::Milliseconds(500); }},
      {"keepalive_time", [](ServerOptions* o) { o->keepalive_time = absl::Hours(25); }},
      {"keepalive_timeout", [](ServerOptions* o) { o->keepalive_timeout = absl::ZeroDuration(); }},
      // gRPC took the port modulo 2^16 (70000 listened on 4464, 65536 on any free port) and a
      // missing one as 443.
      {"listen", [](ServerOptions* o) { o->listen = "127.0.0.1:70000"; }},
      {"listen", [](ServerOptions* o) { o->listen = "127.0.0.1:65536"; }},
      {"listen", [](ServerOptions* o) { o->listen = "127.0.0.1:"; }},
      {"listen", [](ServerOptions* o) { o->listen = "127.0.0.1"; }},
      {"listen", [](ServerOptions* o) { o->listen = "127.0.0.1:-1"; }},
      {"listen", [](ServerOptions* o) { o->listen = "127.0.0.1:50051x"; }},
      {"listen", [](ServerOptions* o) { o->listen = "127.0.0.1:0000050051"; }},
      {"listen", [](ServerOptions* o) { o->listen = "[::1]:"; }},
      {"listen", [](ServerOptions* o) { o->listen = "[::1]:70000"; }},
      {"listen", [](ServerOptions* o) { o->listen = "[::1"; }},
      {"listen", [](ServerOptions* o) { o->listen = "::1:50051"; }},
      {"listen", [](ServerOptions* o) { o->listen = ":50051"; }},
      {"listen", [](ServerOptions* o) { o->listen = "unix:"; }},
      {"shutdown_deadline",
       [](ServerOptions* o) { o->shutdown_deadline = absl::Milliseconds(-1); }},
      {"shutdown_deadline", [](ServerOptions* o) { o->shutdown_deadline = absl::Hours(2); }},
      {"shutdown_deadline",
       [](ServerOptions* o) { o->shutdown_deadline = absl::InfiniteDuration(); }},
  };
  for (const Case& c : cases) {
    ServerOptions options;
    options.listen = "127.0.0.1:0";
    c.edit(&options);
    auto models = std::make_unique<ModelRepository>();
    auto server = TdbnServer::Start(std::move(models), options);
    ASSERT_FALSE(server.ok()) << c.name;
    EXPECT_EQ(server.status().code(), absl::StatusCode::kInvalidArgument) << c.name;
    EXPECT_THAT(server.status().message(), HasSubstr(c.name));
  }
}

// What the address check lets through still listens: a port at either end of the range, a host
// name, IPv6 in brackets and a unix socket.
TEST(ServerOptionsTest, ListenTakesHostPortIpv6AndUnixAddresses) {
  const std::string socket =
      ::testing::TempDir() + "/tdbn_listen_" + std::to_string(getpid()) + ".sock";
  for (const std::string& listen :
       {std::string("127.0.0.1:0"), std::string("localhost:0"), std::string("[::1]:0"),
        std::string("[::]:0"), "unix:" + socket}) {
    if (listen.find("::") != std::string::npos && !std::filesystem::exists("/proc/net/if_inet6")) {
      continue;  // no IPv6 on this host
    }
    ServerOptions options;
    options.listen = listen;
    EXPECT_TRUE(ValidateServerOptions(options).ok()) << listen;
    auto server = TdbnServer::Start(std::make_unique<ModelRepository>(), options);
    EXPECT_TRUE(server.ok()) << listen << ": " << server.status();
  }
  ServerOptions options;
  options.listen = "127.0.0.1:65535";
  EXPECT_TRUE(ValidateServerOptions(options).ok());
  std::filesystem::remove(socket);
}

// A second server on an address in use is refused, and the first goes on serving. gRPC's default
// SO_REUSEPORT let a second tdbn-server on a taken port start "listening", and the kernel dealt
// new connections between the two (a session made on one is NOT_FOUND on the other); on a unix
// socket gRPC unlinked the path and took it over.
TEST(ServerOptionsTest, AnAddressInUseIsRefused) {
  const std::string socket =
      ::testing::TempDir() + "/tdbn_in_use_" + std::to_string(getpid()) + ".sock";
  std::filesystem::remove(socket);
  ServerOptions options;
  options.listen = "127.0.0.1:0";
  auto first_tcp = TdbnServer::Start(std::make_unique<ModelRepository>(), options);
  ASSERT_TRUE(first_tcp.ok()) << first_tcp.status();
  options.listen = "unix:" + socket;
  auto first_unix = TdbnServer::Start(std::make_unique<ModelRepository>(), options);
  ASSERT_TRUE(first_unix.ok()) << first_unix.status();

  for (const std::string& taken :
       {absl::StrCat("127.0.0.1:", (*first_tcp)->port()), "unix:" + socket}) {
    options.listen = taken;
    auto second = TdbnServer::Start(std::make_unique<ModelRepository>(), options);
    EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable) << taken;
    EXPECT_THAT(second.status().message(), HasSubstr("cannot listen on " + taken)) << taken;
    // The first still answers there.
    auto channel = grpc::CreateChannel(taken, grpc::InsecureChannelCredentials());
    auto health = grpc::health::v1::Health::NewStub(channel);
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    grpc::health::v1::HealthCheckRequest request;
    grpc::health::v1::HealthCheckResponse response;
    EXPECT_TRUE(health->Check(&context, request, &response).ok()) << taken;
  }
  // A socket file left by a server that is gone does not stand in the way.
  (*first_unix)->Shutdown(absl::Seconds(1));
  first_unix->reset();
  if (!std::filesystem::exists(socket)) {  // gRPC removed its socket: leave one nobody listens on
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    socket.copy(address.sun_path, sizeof address.sun_path - 1);
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    ASSERT_EQ(bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address), 0);
    close(fd);
  }
  ASSERT_TRUE(std::filesystem::is_socket(socket));
  options.listen = "unix:" + socket;
  auto again = TdbnServer::Start(std::make_unique<ModelRepository>(), options);
  EXPECT_TRUE(again.ok()) << again.status();
  again->reset();
  std::filesystem::remove(socket);
}

// A certificate and key that do not make a pair gRPC can serve are refused at Start, saying what
// is wrong with which file: without a reload interval gRPC's own failure read "cannot listen on
// <address>", and with one gRPC took the pair and every handshake failed afterwards.
TEST(ServerSecurityTest, ABadCertificateOrKeyIsRefusedAtStartNamingIt) {
  if (std::system("openssl version > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "openssl not found: cannot generate a test certificate";
  }
  const std::string dir = ::testing::TempDir() + "/tdbn_tls_bad_" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  for (const char* name : {"a", "b"}) {
    const std::string cmd =
        std::string("openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost ") +
        "-keyout " + dir + "/" + name + "-key.pem -out " + dir + "/" + name +
        "-cert.pem > /dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
  }
  const std::string cert = ReadAll(dir + "/a-cert.pem"), key = ReadAll(dir + "/a-key.pem");
  const std::string other_key = ReadAll(dir + "/b-key.pem");
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir + "/" + name) << text;
    return dir + "/" + name;
  };
  struct Case {
    std::string what, cert_pem, key_pem;
    std::string expected;  // in the message
  };
  const std::vector<Case> cases = {
      {"mismatched pair", cert, other_key, "do not match"},
      {"garbage certificate", "not a certificate\n", key, "no PEM certificate"},
      {"truncated certificate", cert.substr(0, cert.size() / 2), key,
       "not a valid PEM certificate chain"},
      {"key as certificate", key, key, "no PEM certificate"},
      {"garbage key", cert, "not a key\n", "no unencrypted PEM private key"},
      {"certificate as key", cert, cert, "no unencrypted PEM private key"},
  };
  for (const Case& c : cases) {
    for (const bool reload : {false, true}) {
      ServerOptions options;
      options.listen = "127.0.0.1:0";
      if (reload) {
        options.tls_cert_file = write("cert.pem", c.cert_pem);
        options.tls_key_file = write("key.pem", c.key_pem);
        options.tls_reload_interval = absl::Seconds(1);
      } else {
        options.tls_cert_pem = c.cert_pem;
        options.tls_key_pem = c.key_pem;
      }
      auto server = TdbnServer::Start(std::make_unique<ModelRepository>(), options);
      ASSERT_FALSE(server.ok()) << c.what << (reload ? " (reload)" : "");
      EXPECT_EQ(server.status().code(), absl::StatusCode::kInvalidArgument) << c.what;
      EXPECT_THAT(server.status().message(), HasSubstr("TLS: ")) << c.what;
      EXPECT_THAT(server.status().message(), HasSubstr(c.expected))
          << c.what << (reload ? " (reload)" : "");
      if (reload) {  // names the file
        EXPECT_THAT(server.status().message(), HasSubstr(dir + "/")) << c.what;
      }
    }
  }
  {  // Reload mode reads the files at Start: one that is missing is said so.
    ServerOptions options;
    options.listen = "127.0.0.1:0";
    options.tls_cert_file = dir + "/missing.pem";
    options.tls_key_file = write("key.pem", key);
    options.tls_reload_interval = absl::Seconds(1);
    auto server = TdbnServer::Start(std::make_unique<ModelRepository>(), options);
    ASSERT_FALSE(server.ok());
    EXPECT_EQ(server.status().code(), absl::StatusCode::kNotFound);
    EXPECT_THAT(server.status().message(), HasSubstr("TLS: tls_cert: cannot open " + dir));
  }
  {  // The good pair, both ways, still serves.
    ServerOptions options;
    options.listen = "127.0.0.1:0";
    options.tls_cert_pem = cert;
    options.tls_key_pem = key;
    EXPECT_TRUE(TdbnServer::Start(std::make_unique<ModelRepository>(), options).ok());
    options.tls_cert_file = write("cert.pem", cert);
    options.tls_key_file = write("key.pem", key);
    options.tls_reload_interval = absl::Seconds(1);
    EXPECT_TRUE(TdbnServer::Start(std::make_unique<ModelRepository>(), options).ok());
  }
  std::filesystem::remove_all(dir);
}

// Shutdown's deadline is added to the clock without overflowing: an infinite one waits for open
// calls (chrono's sum overflowed, and the server gave up on them within about a second).
TEST(ServerShutdownTest, AnInfiniteDeadlineWaitsForOpenCalls) {
  auto server = StartServer();
  ASSERT_NE(server, nullptr);
  // A reader that never reads holds its call open past the shutdown: its final status waits
  // behind frames flow control does not let through (without BDP probing the window stays at
  // what the client reads).
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  auto stub = Connect(server->port(), args);
  const std::string id = CreateSession(stub.get());
  grpc::ClientContext ctx;
  SetDeadline(&ctx, 60);
  auto stream = stub->StreamMotion(&ctx);
  ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_AS_FAST_AS_READ));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the window fills
  std::atomic<bool> done{false};
  std::thread shutdown([&] {
    server->Shutdown(absl::InfiniteDuration());
    done = true;
  });
  std::this_thread::sleep_for(std::chrono::seconds(3));
  EXPECT_FALSE(done.load()) << "Shutdown(InfiniteDuration) gave up on an open call";
  ctx.TryCancel();  // the call ends: Shutdown returns
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!done.load() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(done.load()) << "Shutdown did not return once the call ended";
  shutdown.join();
  stream->Finish();
}

// A server with explicit thread and loop counts streams like the default one, and a session moves
// between its loops (AS_FAST_AS_READ's, then REALTIME's on a resume) without a gap or a repeat.
TEST(ServerOptionsTest, OneStepThreadAndOneFastLoopStillStream) {
  ServerOptions options;
  options.step_threads = 1;
  options.fast_loops = 1;
  auto server = StartServer(options);
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(server->PacingDescription(),
            "REALTIME: 1 loop x 1 threads; AS_FAST_AS_READ: 1 loops x 2 threads");
  // A default channel: its HTTP/2 window grows with loopback's bandwidth, and when the reader
  // stops the server has written ~1,000 frames it never read, more than the 256 retained. The
  // resume makes them again from the session's checkpoints (before those, it was OUT_OF_RANGE in
  // about one run in four).
  auto stub = Connect(server->port());
  grpc::ClientContext cctx;
  SetDeadline(&cctx);
  v1::CreateSessionRequest req;
  req.set_model("walkrun");
  v1::CreateSessionResponse created;
  ASSERT_TRUE(stub->CreateSession(&cctx, req, &created).ok());
  grpc::ClientContext sctx;
  SetDeadline(&sctx);
  auto stream = stub->StreamMotion(&sctx);
  v1::StreamMotionRequest attach;
  attach.mutable_attach()->set_session_id(created.session_id());
  attach.mutable_attach()->set_pacing(v1::PACING_AS_FAST_AS_READ);
  ASSERT_TRUE(stream->Write(attach));
  int64_t next = 0;
  v1::StreamMotionResponse resp;
  while (next < 100 && stream->Read(&resp)) {
    for (const v1::Frame& f : resp.frames().frames()) ASSERT_EQ(f.index(), next++);
  }
  EXPECT_GE(next, 100);  // whole chunks
  sctx.TryCancel();
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);

  // Resumed REALTIME from the frame after the last one read, once the server has seen the cancel:
  // it may have made more (retained or made again), and the stream goes on from exactly there.
  ASSERT_TRUE(WaitDetached(stub.get(), created.session_id()));
  grpc::ClientContext rctx;
  SetDeadline(&rctx);
  auto resumed = stub->StreamMotion(&rctx);
  attach.mutable_attach()->set_pacing(v1::PACING_REALTIME);
  attach.mutable_attach()->set_from_frame(next);
  ASSERT_TRUE(resumed->Write(attach));
  const int64_t until = next + 5;
  while (next < until && resumed->Read(&resp)) {
    for (const v1::Frame& f : resp.frames().frames()) ASSERT_EQ(f.index(), next++);
  }
  EXPECT_GE(next, until);
  rctx.TryCancel();
  resumed->Finish();
  server->Shutdown(absl::Seconds(2));
}

}  // namespace
}  // namespace tdbn::server
