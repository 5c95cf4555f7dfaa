// The client library and the tdbn-client / tdbn-load binaries against a real server with a real
// (small, quickly trained) walk/run model: streaming, steering, resumption after a broken
// connection, health exit codes, BVH/CSV outputs read back, and a short load run.
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/synchronization/notification.h"
#include "absl/time/clock.h"
#include "client/motion_client.h"
#include "client/multi_stream.h"
#include "client/steering.h"
#include "client/task_timer.h"
#include "client/transient.h"
#include "core/io/model_file.h"
#include "core/mocap/bvh.h"
#include "core/util/file.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "server/model_repository.h"
#include "server/server.h"
#include "tests/common/subprocess.h"
#include "tests/common/tcp_proxy.h"
#include "tests/common/test_model.h"

namespace tdbn {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using Process = testing::Subprocess;
using testing::BinaryDir;

// One in-process tdbn server (the server's own library, on a free loopback port) for the whole
// binary; the CLI binaries connect to it like to any other server. Made by the first test that
// needs it, shut down after the last (before main waits for gRPC to end).
class Environment {
 public:
  static Environment& Get() {
    if (instance() == nullptr) instance() = new Environment();
    return *instance();
  }
  static void ShutDownIfStarted() {
    if (instance() == nullptr) return;
    instance()->in_process->Shutdown(absl::Seconds(5));
    instance()->in_process.reset();
  }

  fs::path dir;
  std::unique_ptr<server::TdbnServer> in_process;

  std::string address() const { return absl::StrCat("127.0.0.1:", in_process->port()); }
  std::string in_process_address() const { return address(); }

 private:
  Environment() {
    dir = fs::temp_directory_path() / absl::StrCat("tdbn_client_test_", getpid());
    fs::create_directories(dir);
    // The environment lives for the whole process (servers keep threads); its files do not.
    static const fs::path to_remove = dir;
    std::atexit([] {
      std::error_code ignored;
      fs::remove_all(to_remove, ignored);
    });
    auto models = std::make_unique<server::ModelRepository>();
    if (!models->Add("default", testing::WalkRunModel()).ok()) std::abort();
    server::ServerOptions options;
    options.listen = "127.0.0.1:0";
    options.max_sessions = 5000;  // room for DISABLED_Figures
    auto started = server::TdbnServer::Start(std::move(models), options);
    if (!started.ok()) {
      std::fprintf(stderr, "server: %s\n", started.status().ToString().c_str());
      std::abort();
    }
    in_process = std::move(*started);
  }
  static Environment*& instance() {
    static Environment* env = nullptr;
    return env;
  }
};

class InProcessServerTeardown : public ::testing::Environment {
 public:
  void TearDown() override { tdbn::Environment::ShutDownIfStarted(); }
};
[[maybe_unused]] ::testing::Environment* const kInProcessServerTeardown =
    ::testing::AddGlobalTestEnvironment(new InProcessServerTeardown);

std::unique_ptr<MotionClient> ConnectTo(const std::string& address) {
  ClientOptions options;
  options.target = address;
  auto client = MotionClient::Connect(options);
  EXPECT_TRUE(client.ok()) << client.status();
  return std::move(*client);
}

std::string CreateSession(MotionClient& client, const std::string& control = "walk") {
  v1::CreateSessionRequest request;
  request.set_model("default");
  request.set_seed(3);
  request.mutable_initial_control()->set_named(control);
  auto created = client.CreateSession(request);
  EXPECT_TRUE(created.ok()) << created.status();
  return created.ok() ? created->session_id() : "";
}

// A pull-mode REALTIME stream that ends after `frames` frames.
absl::StatusOr<std::unique_ptr<MotionStream>> RealtimeStream(MotionClient& client,
                                                             const std::string& session,
                                                             int frames) {
  StreamOptions options;
  options.pacing = v1::PACING_REALTIME;
  options.max_frames = frames;
  return client.Stream(session, options);
}

// Through `proxy`, with the quickest keepalive the server accepts (5 s) and a 1 s timeout, so
// that a path the proxy silences is noticed within seconds.
ClientOptions KeepaliveThrough(const testing::TcpProxy& proxy) {
  ClientOptions options;
  options.target = absl::StrCat("127.0.0.1:", proxy.port());
  options.keepalive_time = absl::Seconds(5);
  options.keepalive_timeout = absl::Seconds(1);
  return options;
}

// Through `proxy`, re-attaching up to `attempts` times, the first after `first_backoff`.
ClientOptions ReattachingThrough(const testing::TcpProxy& proxy, int attempts,
                                 absl::Duration first_backoff) {
  ClientOptions options;
  options.target = absl::StrCat("127.0.0.1:", proxy.port());
  options.max_reconnect_attempts = attempts;
  options.reconnect_initial_backoff = first_backoff;
  options.reconnect_max_backoff = std::max(options.reconnect_max_backoff, first_backoff);
  return options;
}

TEST(MotionClientTest, DescribesTheModel) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  auto models = client->ListModels();
  ASSERT_TRUE(models.ok()) << models.status();
  ASSERT_EQ(models->size(), 1u);
  auto model = client->GetModel("default");
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(model->joint_channels_size(), 59);
  EXPECT_DOUBLE_EQ(model->fps(), 40);
  ASSERT_EQ(model->controls_size(), 2);
  EXPECT_EQ(model->controls(0).name(), "walk");
  EXPECT_EQ(model->controls(1).name(), "run");
  auto missing = client->GetModel("nope");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("GetModel"));
}

TEST(MotionClientTest, UnaryCallsFailFastWithoutAServer) {
  ClientOptions options;
  options.target = "127.0.0.1:1";  // nothing listens on port 1
  options.rpc_timeout = absl::Seconds(2);
  auto client = MotionClient::Connect(options);
  ASSERT_TRUE(client.ok());
  const auto start = std::chrono::steady_clock::now();
  auto models = (*client)->ListModels();
  EXPECT_EQ(models.status().code(), absl::StatusCode::kUnavailable) << models.status();
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(3));
  EXPECT_FALSE((*client)->CheckHealth().ok());
  ClientOptions bad = options;
  bad.tls_ca_file = "/nonexistent/ca.pem";
  EXPECT_EQ(MotionClient::Connect(bad).status().code(), absl::StatusCode::kNotFound);
}

TEST(MotionClientTest, StreamsContiguousFramesAndSteers) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  const std::string session = CreateSession(*client);
  auto stream = RealtimeStream(*client, session, 60);
  ASSERT_TRUE(stream.ok());
  std::vector<v1::Frame> frames;
  // Steer from another thread while this one reads.
  std::thread steer;
  while (frames.size() < 60) {
    auto f = (*stream)->Next(absl::Seconds(10));
    ASSERT_TRUE(f.has_value());
    if (frames.size() == 10) {
      steer = std::thread([&] {
        EXPECT_TRUE((*stream)->SetControl(v1::Control()).code() ==
                    absl::StatusCode::kInvalidArgument);
        v1::Control run;
        run.set_named("run");
        EXPECT_TRUE((*stream)->SetControl(run).ok());
      });
    }
    frames.push_back(std::move(f->frame));
  }
  steer.join();
  EXPECT_TRUE((*stream)->Finish().ok());
  StreamCounters c = (*stream)->counters();
  EXPECT_EQ(c.frames, 60);
  EXPECT_EQ(c.gaps, 0);
  EXPECT_EQ(c.repeats, 0);
  for (size_t i = 0; i < frames.size(); ++i) EXPECT_EQ(frames[i].index(), static_cast<int64_t>(i));
  EXPECT_EQ(frames.front().control().named(), "walk");
  EXPECT_EQ(frames.back().control().named(), "run");
  EXPECT_EQ(frames.back().joint_angles_deg_size(), 59);
  EXPECT_TRUE(client->CloseSession(session).ok());
}

// Scheduled steering on the stream itself: the control and the perturbation land on the frames
// asked for, also when the connection breaks right after they were sent (they are resent, and
// the server applies each once).
TEST(MotionClientTest, ScheduledSteeringLandsOnItsFramesThroughABreak) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  const std::string session = CreateSession(*client);
  auto stream = RealtimeStream(*client, session, 60);
  ASSERT_TRUE(stream.ok());
  v1::Control run;
  run.set_named("run");
  EXPECT_EQ((*stream)->SetControl(run, -1).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ((*stream)->Perturb(v1::BODY_PART_UNSPECIFIED, 22, 10, 30).code(),
            absl::StatusCode::kInvalidArgument);
  // Sizes the server would end the stream over are refused before they are sent.
  EXPECT_EQ((*stream)->Perturb(v1::BODY_PART_LEFT_LEG, 0, 10, 30).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ((*stream)->Perturb(v1::BODY_PART_LEFT_LEG, 22, 100001, 30).code(),
            absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE((*stream)->SetControl(run, 20).ok());
  ASSERT_TRUE((*stream)->Perturb(v1::BODY_PART_LEFT_LEG, 22, 10, 30).ok());
  (*stream)->BreakConnectionForTesting();
  std::vector<v1::Frame> frames;
  while (frames.size() < 60) {
    auto f = (*stream)->Next(absl::Seconds(10));
    ASSERT_TRUE(f.has_value()) << (*stream)->Finish();
    frames.push_back(std::move(f->frame));
  }
  EXPECT_TRUE((*stream)->Finish().ok());
  const StreamCounters c = (*stream)->counters();
  EXPECT_GE(c.reconnects, 1);
  EXPECT_EQ(c.gaps, 0);
  EXPECT_EQ(c.repeats, 0);
  // A break before the first Attached came back starts the stream where the session then is.
  ASSERT_LE(frames.front().index(), 10);
  for (size_t i = 0; i < frames.size(); ++i) {
    const int64_t index = frames[i].index();
    ASSERT_EQ(index, frames.front().index() + static_cast<int64_t>(i));
    EXPECT_EQ(frames[i].control().named(), index < 20 ? "walk" : "run") << index;
    EXPECT_EQ(frames[i].perturbed(), index >= 30 && index < 40) << index;
  }
  EXPECT_TRUE(client->CloseSession(session).ok());
}

// The frames a reader gets do not depend on how it reads: pulled through a queue so small that
// reads pause and resume (the message each read parses into is renewed meanwhile), or pushed to
// on_frame (whose frames are reused read after read). Two sessions with the same seed generate the
// same motion; chunks of several frames make every read carry more than one.
TEST(MotionClientTest, PulledAndPushedFramesAreTheSameMotion) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  constexpr int kFrames = 300;
  StreamOptions base;
  base.pacing = v1::PACING_AS_FAST_AS_READ;
  base.max_frames_per_chunk = 16;
  base.max_frames = kFrames;

  std::vector<v1::Frame> pushed;
  {
    absl::Notification done;
    StreamOptions options = base;
    options.on_frame = [&pushed](const ReceivedFrame& f) { pushed.push_back(f.frame); };
    options.on_done = [&done](const absl::Status&) { done.Notify(); };
    auto stream = client->Stream(CreateSession(*client), options);
    ASSERT_TRUE(stream.ok());
    ASSERT_TRUE(done.WaitForNotificationWithTimeout(absl::Seconds(30)));
    EXPECT_TRUE((*stream)->Finish().ok());
  }

  std::vector<v1::Frame> pulled;
  StreamOptions options = base;
  options.queue_capacity = 4;
  auto stream = client->Stream(CreateSession(*client), options);
  ASSERT_TRUE(stream.ok());
  while (pulled.size() < static_cast<size_t>(kFrames)) {
    if (pulled.size() % 50 == 0) absl::SleepFor(absl::Milliseconds(20));  // let the queue fill
    auto f = (*stream)->Next(absl::Seconds(10));
    ASSERT_TRUE(f.has_value()) << "after " << pulled.size() << " frames";
    pulled.push_back(std::move(f->frame));
  }
  EXPECT_TRUE((*stream)->Finish().ok());

  ASSERT_EQ(pushed.size(), pulled.size());
  for (size_t i = 0; i < pulled.size(); ++i) {
    EXPECT_EQ(pulled[i].index(), static_cast<int64_t>(i));
    // The server's wall clock differs between the two sessions; everything else must not.
    pulled[i].clear_server_time_unix_ns();
    pushed[i].clear_server_time_unix_ns();
    ASSERT_EQ(pulled[i].SerializeAsString(), pushed[i].SerializeAsString()) << "frame " << i;
  }
  EXPECT_EQ(pulled.back().joint_angles_deg_size(), 59);
  EXPECT_TRUE(pulled.back().has_root());
  EXPECT_EQ(pulled.back().control().named(), "walk");
}

// A pull stream whose last frame (max_frames) also fills its queue ends by itself: it goes on
// reading to see the call end, though nobody takes a frame.
TEST(MotionClientTest, APullStreamThatFillsItsQueueWithItsLastFrameEndsByItself) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  StreamOptions options;
  options.pacing = v1::PACING_AS_FAST_AS_READ;
  options.max_frames_per_chunk = 16;
  options.max_frames = 64;
  options.queue_capacity = 64;
  const std::string session = CreateSession(*client);
  auto stream = client->Stream(session, options);
  ASSERT_TRUE(stream.ok()) << stream.status();
  EXPECT_TRUE((*stream)->WaitDone(absl::Seconds(10))) << "never saw its call end";
  int64_t next = 0;
  while (std::optional<ReceivedFrame> f = (*stream)->Next(absl::Seconds(1))) {
    EXPECT_EQ(f->frame.index(), next++);
  }
  EXPECT_EQ(next, 64);
  EXPECT_TRUE((*stream)->Finish().ok());
  EXPECT_TRUE(client->CloseSession(session).ok());
}

// Steering a stream nobody reads: its acks stop coming back, the server stops reading (flow
// control), and the stream refuses more once it holds kMaxUnackedSteering unacknowledged
// messages, instead of growing without bound.
TEST(MotionClientTest, SteeringAStreamNobodyReadsIsRefusedOnceTooMuchIsUnacknowledged) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  const std::string session = CreateSession(*client);
  StreamOptions options;  // pull mode, never read
  options.queue_capacity = 4;
  auto stream = client->Stream(session, options);
  ASSERT_TRUE(stream.ok()) << stream.status();
  // Four frames fill the queue within 0.1 s; from then on nothing is read, acks included.
  absl::SleepFor(absl::Milliseconds(500));
  v1::Control walk;
  walk.set_named("walk");
  absl::Status status;
  size_t sent = 0;
  while (sent < 4 * client::kMaxUnackedSteering && (status = (*stream)->SetControl(walk)).ok()) {
    ++sent;
  }
  EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted) << status;
  EXPECT_EQ(sent, client::kMaxUnackedSteering);
  EXPECT_TRUE((*stream)->Finish().ok());
  EXPECT_EQ((*stream)->SetControl(walk).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(client->CloseSession(session).ok());
}

// on_done runs before Finish() returns (so what it uses may be destroyed after Finish), and it
// may itself finish the stream.
TEST(MotionClientTest, FinishReturnsAfterOnDoneAndOnDoneMayFinish) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  const std::string session = CreateSession(*client);
  std::atomic<bool> on_done_returned{false};
  std::atomic<MotionStream*> self{nullptr};
  absl::Notification started;
  StreamOptions options;
  options.pacing = v1::PACING_AS_FAST_AS_READ;
  options.max_frames = 20;
  options.on_frame = [](const ReceivedFrame&) {};
  options.on_done = [&](const absl::Status&) {
    started.WaitForNotification();
    absl::SleepFor(absl::Milliseconds(300));
    EXPECT_TRUE(self.load()->Finish().ok());  // from on_done's own thread: no deadlock
    on_done_returned = true;
  };
  auto stream = client->Stream(session, options);
  ASSERT_TRUE(stream.ok()) << stream.status();
  self = stream->get();
  started.Notify();
  ASSERT_TRUE((*stream)->WaitDone(absl::Seconds(10)));
  EXPECT_TRUE((*stream)->Finish().ok());
  EXPECT_TRUE(on_done_returned.load()) << "Finish() returned while on_done was still running";
  EXPECT_TRUE(client->CloseSession(session).ok());
}

// REALTIME StreamMany options that append each slot's frames to (*frames)[slot] under *mu.
MultiStreamOptions CollectFramesBySlot(int frames_per_session, std::mutex* mu,
                                       std::vector<std::vector<v1::Frame>>* frames) {
  MultiStreamOptions options;
  options.pacing = v1::PACING_REALTIME;
  options.max_frames_per_session = frames_per_session;
  options.on_frame = [mu, frames](uint32_t slot, const ReceivedFrame& f) {
    std::lock_guard<std::mutex> lock(*mu);
    frames->at(slot).push_back(f.frame);
  };
  return options;
}

TEST(MotionClientTest, StreamManyDeliversEverySessionAndSteersBySlot) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  const std::vector<std::string> sessions = {CreateSession(*client), CreateSession(*client),
                                             CreateSession(*client, "run")};
  std::mutex mu;
  std::vector<std::vector<v1::Frame>> frames(3);
  const MultiStreamOptions options = CollectFramesBySlot(60, &mu, &frames);
  auto stream = client->StreamMany(sessions, options);
  ASSERT_TRUE(stream.ok()) << stream.status();
  EXPECT_EQ((*stream)->SetControl(3, v1::Control()).code(), absl::StatusCode::kInvalidArgument);
  // Steer slot 1 once its first frame is in (so that frame shows the control before the change).
  for (int i = 0; i < 1000; ++i) {
    {
      std::lock_guard<std::mutex> lock(mu);
      if (!frames[1].empty()) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  v1::Control run;
  run.set_named("run");
  ASSERT_TRUE((*stream)->SetControl(1, run).ok());
  // Slot 0 scheduled: REALTIME, frame 40 is a second ahead of what is made.
  EXPECT_EQ((*stream)->SetControl(0, run, -3).code(), absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE((*stream)->SetControl(0, run, 40).ok());
  ASSERT_TRUE((*stream)->WaitDone(absl::Seconds(20)));
  EXPECT_TRUE((*stream)->Finish().ok()) << (*stream)->Finish();
  const std::vector<StreamCounters> counters = (*stream)->counters();
  ASSERT_EQ(counters.size(), 3u);
  EXPECT_EQ((*stream)->attached().sessions_size(), 3);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(counters[i].frames, 60) << i;
    EXPECT_EQ(counters[i].gaps, 0) << i;
    EXPECT_EQ(counters[i].repeats, 0) << i;
    ASSERT_EQ(frames[i].size(), 60u) << i;
    for (size_t t = 0; t < frames[i].size(); ++t) EXPECT_EQ(frames[i][t].index(), t) << i;
  }
  for (size_t t = 0; t < frames[0].size(); ++t) {
    EXPECT_EQ(frames[0][t].control().named(), t < 40 ? "walk" : "run") << t;
  }
  EXPECT_EQ(frames[1].front().control().named(), "walk");
  EXPECT_EQ(frames[1].back().control().named(), "run");
  EXPECT_EQ(frames[2].front().control().named(), "run");
  // Bad options fail before any call.
  EXPECT_EQ(client->StreamMany({}, options).status().code(), absl::StatusCode::kInvalidArgument);
  MultiStreamOptions no_callback;
  EXPECT_EQ(client->StreamMany(sessions, no_callback).status().code(),
            absl::StatusCode::kInvalidArgument);
  // An unknown session ends the stream with NOT_FOUND.
  const std::string fresh = CreateSession(*client);
  auto missing = client->StreamMany({fresh, "no-such-session"}, options);
  ASSERT_TRUE(missing.ok());
  ASSERT_TRUE((*missing)->WaitDone(absl::Seconds(10)));
  EXPECT_EQ((*missing)->Finish().code(), absl::StatusCode::kNotFound);
  for (const std::string& s : sessions) EXPECT_TRUE(client->CloseSession(s).ok());
  EXPECT_TRUE(client->CloseSession(fresh).ok());
}

// Steering every session at once: what queues behind the write in flight goes as one steer_many
// and applies in order (slot 0 is sent run, then walk, and ends walking).
TEST(MotionClientTest, StreamManySteersEverySessionAtOnceInOrder) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  constexpr int kSessions = 20;
  std::vector<std::string> sessions;
  for (int i = 0; i < kSessions; ++i) sessions.push_back(CreateSession(*client));
  std::mutex mu;
  std::vector<std::vector<v1::Frame>> frames(kSessions);
  auto stream = client->StreamMany(sessions, CollectFramesBySlot(40, &mu, &frames));
  ASSERT_TRUE(stream.ok()) << stream.status();
  for (int i = 0; i < 1000; ++i) {
    {
      std::lock_guard<std::mutex> lock(mu);
      if (!frames[kSessions - 1].empty()) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  v1::Control run, walk;
  run.set_named("run");
  walk.set_named("walk");
  for (uint32_t slot = 0; slot < kSessions; ++slot)
    ASSERT_TRUE((*stream)->SetControl(slot, run).ok());
  ASSERT_TRUE((*stream)->SetControl(0, walk).ok());
  ASSERT_TRUE((*stream)->WaitDone(absl::Seconds(20)));
  EXPECT_TRUE((*stream)->Finish().ok()) << (*stream)->Finish();
  ASSERT_EQ(frames[0].size(), 40u);
  EXPECT_EQ(frames[0].back().control().named(), "walk");
  for (int i = 1; i < kSessions; ++i) {
    ASSERT_EQ(frames[i].size(), 40u) << i;
    EXPECT_EQ(frames[i].front().control().named(), "walk") << i;
    EXPECT_EQ(frames[i].back().control().named(), "run") << i;
  }
  for (const std::string& s : sessions) EXPECT_TRUE(client->CloseSession(s).ok());
}

// What each slot's frames were, appended by CollectIndices' callback.
struct SlotIndices {
  std::mutex mu;
  std::vector<std::vector<int64_t>> indices;
  std::vector<std::vector<bool>> perturbed;
  std::vector<std::vector<double>> lateness_ms;
  std::vector<std::string> last_control;

  explicit SlotIndices(int slots)
      : indices(slots), perturbed(slots), lateness_ms(slots), last_control(slots) {}
  // Waits until slot `slot` has `n` frames (at most 20 s).
  bool WaitFor(int slot, size_t n) {
    for (int i = 0; i < 4000; ++i) {
      {
        std::lock_guard<std::mutex> lock(mu);
        if (indices[slot].size() >= n) return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return false;
  }
  // Every slot's frames are 0, 1, ... (none lost or repeated), at least `n` of them.
  void ExpectContiguous(size_t n) {
    std::lock_guard<std::mutex> lock(mu);
    for (size_t slot = 0; slot < indices.size(); ++slot) {
      EXPECT_GE(indices[slot].size(), n) << "slot " << slot;
      for (size_t i = 0; i < indices[slot].size(); ++i) {
        ASSERT_EQ(indices[slot][i], static_cast<int64_t>(i)) << "slot " << slot;
      }
    }
  }
};

// The first on_session_ended of a MultiStream: its slot and status code.
struct FirstSessionEnded {
  absl::Notification notification;
  std::atomic<int> slot{-1};
  std::atomic<int> code{0};
  void RecordFrom(MultiStreamOptions* options) {
    options->on_session_ended = [this](uint32_t ended_slot, const absl::Status& status) {
      if (notification.HasBeenNotified()) return;
      slot = static_cast<int>(ended_slot);
      code = static_cast<int>(status.code());
      notification.Notify();
    };
  }
};

MultiStreamOptions CollectIndices(v1::Pacing pacing, int64_t frames_per_session, SlotIndices* out) {
  MultiStreamOptions options;
  options.pacing = pacing;
  options.max_frames_per_session = frames_per_session;
  options.on_frame = [out](uint32_t slot, const ReceivedFrame& f) {
    std::lock_guard<std::mutex> lock(out->mu);
    out->indices[slot].push_back(f.frame.index());
    out->perturbed[slot].push_back(f.frame.perturbed());
    out->lateness_ms[slot].push_back(f.lateness_ms);
    out->last_control[slot] = f.frame.control().named();
  };
  return options;
}

// A paused slot's schedule restarts where the server restarts it: after a 600 ms pause the frames
// of the resumed slot are on time again, not 600 ms late, and the other slot never paused.
TEST(MotionClientTest, StreamManyLatenessFollowsAResumedSchedule) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  const std::vector<std::string> sessions = {CreateSession(*client), CreateSession(*client)};
  SlotIndices got(2);
  auto stream = client->StreamMany(sessions, CollectIndices(v1::PACING_REALTIME, 80, &got));
  ASSERT_TRUE(stream.ok()) << stream.status();
  ASSERT_TRUE(got.WaitFor(0, 20));
  ASSERT_TRUE((*stream)->Pause(0).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  ASSERT_TRUE((*stream)->Resume(0).ok());
  ASSERT_TRUE((*stream)->WaitDone(absl::Seconds(20)));
  EXPECT_TRUE((*stream)->Finish().ok()) << (*stream)->Finish();
  std::lock_guard<std::mutex> lock(got.mu);
  const std::vector<double>& resumed = got.lateness_ms[0];
  ASSERT_EQ(resumed.size(), 80u);
  // The last 20 frames of slot 0 come well after the resume.
  const double worst = *std::max_element(resumed.begin() + 60, resumed.end());
  EXPECT_LT(worst, 100.0) << "the resumed slot's frames measured against the old schedule";
  EXPECT_LT(*std::max_element(got.lateness_ms[1].begin(), got.lateness_ms[1].end()), 100.0);
  for (const std::string& s : sessions) EXPECT_TRUE(client->CloseSession(s).ok());
}

// Connection resets under a MultiStream: it re-attaches every session by itself, each from the
// frame after its last, and steering whose acknowledgement was lost is sent again and applied
// once. Before the first four resets the proxy drops what the server sends for 50 ms, so each
// perturbation reaches the server and is applied while its ack (and those frames) never come
// back; before the fifth it drops both ways, so the requests are lost too. Five perturbations of
// 10 frames must perturb 50 frames. (Without the steering ids' deduplication each of the first
// four resends is applied again a few frames later: 63-65.)
TEST(MotionClientTest, StreamManyReconnectsThroughResetsAndAppliesSteeringOnce) {
  testing::TcpProxy proxy(Environment::Get().in_process->port());
  auto client = ConnectTo(absl::StrCat("127.0.0.1:", proxy.port()));
  const std::vector<std::string> sessions = {CreateSession(*client), CreateSession(*client),
                                             CreateSession(*client)};
  SlotIndices got(3);
  auto stream =
      client->StreamMany(sessions, CollectIndices(v1::PACING_REALTIME, /*frames=*/200, &got));
  ASSERT_TRUE(stream.ok()) << stream.status();
  v1::Control run;
  run.set_named("run");
  for (const size_t at : {30u, 60u, 90u, 120u, 150u}) {
    ASSERT_TRUE(got.WaitFor(0, at)) << (*stream)->Finish();
    const bool last = at == 150;
    if (last) {
      proxy.BlackholeAll();  // this time the requests are lost on the way too
    } else {
      proxy.DropRepliesAll();
    }
    ASSERT_TRUE((*stream)->Perturb(0, v1::BODY_PART_LEFT_LEG, 12, 10).ok());
    if (at == 30) {
      ASSERT_TRUE((*stream)->SetControl(1, run).ok());
    }
    if (last) {
      ASSERT_TRUE((*stream)->SetControl(2, run).ok());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    proxy.ResetAll();
  }
  ASSERT_TRUE((*stream)->WaitDone(absl::Seconds(30)));
  EXPECT_TRUE((*stream)->Finish().ok()) << (*stream)->Finish();
  got.ExpectContiguous(200);
  const std::vector<StreamCounters> counters = (*stream)->counters();
  for (int slot = 0; slot < 3; ++slot) {
    EXPECT_GE(counters[slot].reconnects, 5) << slot;
    EXPECT_EQ(counters[slot].gaps, 0) << slot;
    EXPECT_EQ(counters[slot].repeats, 0) << slot;
  }
  EXPECT_GE(proxy.connections_accepted(), 6);
  std::lock_guard<std::mutex> lock(got.mu);
  EXPECT_EQ(std::count(got.perturbed[0].begin(), got.perturbed[0].end(), true), 50);
  EXPECT_EQ(std::count(got.perturbed[2].begin(), got.perturbed[2].end(), true), 0);
  EXPECT_EQ(got.last_control[1], "run");
  EXPECT_EQ(got.last_control[2], "run");  // sent into the blackhole, so sent again
  for (const std::string& s : sessions) EXPECT_TRUE(client->CloseSession(s).ok());
}

// A session of the stream closed by someone else ends its slot alone; steering it is refused at
// the call, and a re-attach after a reset leaves it out (attaching it would fail the whole call
// with NOT_FOUND), so the other sessions go on to their last frame.
TEST(MotionClientTest, StreamManyReattachesWithoutASessionThatEnded) {
  testing::TcpProxy proxy(Environment::Get().in_process->port());
  auto client = ConnectTo(absl::StrCat("127.0.0.1:", proxy.port()));
  const std::vector<std::string> sessions = {CreateSession(*client), CreateSession(*client),
                                             CreateSession(*client)};
  SlotIndices got(3);
  MultiStreamOptions options = CollectIndices(v1::PACING_REALTIME, 120, &got);
  FirstSessionEnded ended;
  ended.RecordFrom(&options);
  auto stream = client->StreamMany(sessions, options);
  ASSERT_TRUE(stream.ok()) << stream.status();
  ASSERT_TRUE(got.WaitFor(1, 20));
  ASSERT_TRUE(client->CloseSession(sessions[1]).ok());
  ASSERT_TRUE(ended.notification.WaitForNotificationWithTimeout(absl::Seconds(10)));
  EXPECT_EQ(ended.slot.load(), 1);
  EXPECT_EQ(ended.code.load(), static_cast<int>(absl::StatusCode::kCancelled));
  v1::Control run;
  run.set_named("run");
  EXPECT_EQ((*stream)->SetControl(1, run).code(), absl::StatusCode::kFailedPrecondition);
  proxy.ResetAll();
  ASSERT_TRUE((*stream)->WaitDone(absl::Seconds(30)));
  EXPECT_TRUE((*stream)->Finish().ok()) << (*stream)->Finish();
  const std::vector<StreamCounters> counters = (*stream)->counters();
  EXPECT_EQ(counters[0].frames, 120);
  EXPECT_EQ(counters[2].frames, 120);
  EXPECT_LT(counters[1].frames, 120);
  EXPECT_GE(counters[0].reconnects, 1);
  EXPECT_EQ(counters[1].reconnects, 0);
  for (int slot : {0, 2}) {
    EXPECT_EQ(counters[slot].gaps, 0) << slot;
  }
  EXPECT_TRUE(client->CloseSession(sessions[0]).ok());
  EXPECT_TRUE(client->CloseSession(sessions[2]).ok());
}

// A MultiStream whose path dies silently: the client's keepalive notices, and the re-attach on a
// new connection takes the sessions back from the call the server still has open (the same
// steering ids), so every session goes on without a gap.
TEST(MotionClientTest, StreamManyReconnectsThroughAConnectionThatWentSilent) {
  testing::TcpProxy proxy(Environment::Get().in_process->port());
  auto client = MotionClient::Connect(KeepaliveThrough(proxy));
  ASSERT_TRUE(client.ok()) << client.status();
  const std::vector<std::string> sessions = {CreateSession(**client), CreateSession(**client)};
  SlotIndices got(2);
  auto stream = (*client)->StreamMany(
      sessions, CollectIndices(v1::PACING_AS_FAST_AS_READ, /*frames=*/2000, &got));
  ASSERT_TRUE(stream.ok()) << stream.status();
  ASSERT_TRUE(got.WaitFor(0, 300) && got.WaitFor(1, 300));
  proxy.BlackholeAll();
  ASSERT_TRUE((*stream)->WaitDone(absl::Seconds(30)));
  EXPECT_TRUE((*stream)->Finish().ok()) << (*stream)->Finish();
  got.ExpectContiguous(2000);
  for (const StreamCounters& c : (*stream)->counters()) {
    EXPECT_GE(c.reconnects, 1);
  }
  for (const std::string& s : sessions) EXPECT_TRUE((*client)->CloseSession(s).ok());
}

// With the server gone for good, the stream tries ClientOptions::max_reconnect_attempts times and
// ends UNAVAILABLE, saying so.
TEST(MotionClientTest, StreamManyGivesUpWhenTheServerStaysAway) {
  auto proxy = std::make_unique<testing::TcpProxy>(Environment::Get().in_process->port());
  auto client = MotionClient::Connect(ReattachingThrough(*proxy, 2, absl::Milliseconds(20)));
  ASSERT_TRUE(client.ok()) << client.status();
  const std::vector<std::string> sessions = {CreateSession(**client)};
  SlotIndices got(1);
  auto stream = (*client)->StreamMany(sessions, CollectIndices(v1::PACING_REALTIME, 0, &got));
  ASSERT_TRUE(stream.ok()) << stream.status();
  ASSERT_TRUE(got.WaitFor(0, 5));
  proxy.reset();  // closes the listener and every connection
  ASSERT_TRUE((*stream)->WaitDone(absl::Seconds(30)));
  const absl::Status status = (*stream)->Finish();
  EXPECT_EQ(status.code(), absl::StatusCode::kUnavailable) << status;
  EXPECT_THAT(status.message(), HasSubstr("gave up after 2 reconnection attempts"));
  auto direct = ConnectTo(Environment::Get().in_process_address());
  EXPECT_TRUE(direct->CloseSession(sessions[0]).ok());
}

// Without reconnection (max_reconnect_attempts 0) a broken MultiStream ends with the error, and
// a new StreamMany with its ResumeOptions() goes on where each session stopped.
TEST(MotionClientTest, StreamManyResumeOptionsGoOnWhereEachSessionStopped) {
  testing::TcpProxy proxy(Environment::Get().in_process->port());
  ClientOptions client_options;
  client_options.target = absl::StrCat("127.0.0.1:", proxy.port());
  client_options.max_reconnect_attempts = 0;
  auto client = MotionClient::Connect(client_options);
  ASSERT_TRUE(client.ok()) << client.status();
  const std::vector<std::string> sessions = {CreateSession(**client), CreateSession(**client)};
  SlotIndices got(2);
  MultiStreamOptions options = CollectIndices(v1::PACING_AS_FAST_AS_READ, 100, &got);
  MultiStreamOptions bad = options;
  bad.steering_ids = {1};
  EXPECT_EQ((*client)->StreamMany(sessions, bad).status().code(),
            absl::StatusCode::kInvalidArgument);
  auto first = (*client)->StreamMany(sessions, options);
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_TRUE((*first)->WaitDone(absl::Seconds(20)));
  ASSERT_TRUE((*first)->Finish().ok());
  options = (*first)->ResumeOptions();
  ASSERT_EQ(options.from_frames.size(), 2u);
  EXPECT_EQ(options.from_frames[0], 100);
  options.max_frames_per_session = 0;
  auto broken = (*client)->StreamMany(sessions, options);
  ASSERT_TRUE(broken.ok()) << broken.status();
  ASSERT_TRUE(got.WaitFor(0, 300) && got.WaitFor(1, 300));
  proxy.ResetAll();
  ASSERT_TRUE((*broken)->WaitDone(absl::Seconds(20)));
  const absl::Status broken_status = (*broken)->Finish();
  EXPECT_TRUE(client::IsTransient(grpc::Status(static_cast<grpc::StatusCode>(broken_status.code()),
                                               std::string(broken_status.message()))))
      << broken_status;
  // As a game server would: resume, and if the channel is still dropping the dead connection
  // (UNAVAILABLE), resume again from what that call left.
  MultiStreamOptions resume = (*broken)->ResumeOptions();
  absl::Status resumed_status;
  for (int attempt = 0; attempt < 5; ++attempt) {
    resume.max_frames_per_session = 200;
    auto resumed = (*client)->StreamMany(sessions, resume);
    ASSERT_TRUE(resumed.ok()) << resumed.status();
    ASSERT_TRUE((*resumed)->WaitDone(absl::Seconds(20)));
    resumed_status = (*resumed)->Finish();
    if (resumed_status.code() != absl::StatusCode::kUnavailable) break;
    resume = (*resumed)->ResumeOptions();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(resumed_status.ok()) << resumed_status;
  got.ExpectContiguous(500);  // slot by slot, every frame from 0 once, across the three calls
  for (const std::string& s : sessions) EXPECT_TRUE((*client)->CloseSession(s).ok());
}

// A new StreamMany from ResumeOptions() carries each slot's steering sequence on: the server
// remembers the highest it has seen under the steering id, so a stream numbering from 1 again
// would have its steering acked as duplicates and never applied.
TEST(MotionClientTest, StreamManyResumeOptionsCarryTheSteeringSequencesOn) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  const std::vector<std::string> sessions = {CreateSession(*client)};
  SlotIndices got(1);
  auto first = client->StreamMany(sessions, CollectIndices(v1::PACING_REALTIME, 40, &got));
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_TRUE(got.WaitFor(0, 5));
  v1::Control walk;
  walk.set_named("walk");
  for (int i = 0; i < 3; ++i) ASSERT_TRUE((*first)->SetControl(0, walk).ok());
  ASSERT_TRUE((*first)->WaitDone(absl::Seconds(20)));
  ASSERT_TRUE((*first)->Finish().ok());
  MultiStreamOptions resume = (*first)->ResumeOptions();
  ASSERT_EQ(resume.first_sequences.size(), 1u);
  EXPECT_EQ(resume.first_sequences[0], 4u);
  resume.max_frames_per_session = 60;
  auto second = client->StreamMany(sessions, resume);
  ASSERT_TRUE(second.ok()) << second.status();
  ASSERT_TRUE(got.WaitFor(0, 50));
  v1::Control run;
  run.set_named("run");
  ASSERT_TRUE((*second)->SetControl(0, run).ok());
  ASSERT_TRUE((*second)->WaitDone(absl::Seconds(20)));
  EXPECT_TRUE((*second)->Finish().ok());
  {
    std::lock_guard<std::mutex> lock(got.mu);
    EXPECT_EQ(got.last_control[0], "run") << "the resumed stream's steering was not applied";
  }
  got.ExpectContiguous(100);
  EXPECT_TRUE(client->CloseSession(sessions[0]).ok());
}

// A session closed while the connection was down: its session_ended went with the connection, and
// the re-attach (all or nothing) fails NOT_FOUND. The stream finds which session is gone, reports
// it (NOT_FOUND), and goes on with the others from where they stopped.
TEST(MotionClientTest, StreamManyGoesOnWithoutASessionClosedWhileItReconnected) {
  testing::TcpProxy proxy(Environment::Get().in_process->port());
  auto client = ConnectTo(absl::StrCat("127.0.0.1:", proxy.port()));
  auto direct = ConnectTo(Environment::Get().in_process_address());
  const std::vector<std::string> sessions = {CreateSession(*client), CreateSession(*client)};
  SlotIndices got(2);
  MultiStreamOptions options = CollectIndices(v1::PACING_REALTIME, 120, &got);
  FirstSessionEnded ended;
  ended.RecordFrom(&options);
  auto stream = client->StreamMany(sessions, options);
  ASSERT_TRUE(stream.ok()) << stream.status();
  ASSERT_TRUE(got.WaitFor(0, 20));
  proxy.BlackholeAll();  // the session_ended below is lost on the way
  ASSERT_TRUE(direct->CloseSession(sessions[1]).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  proxy.ResetAll();
  ASSERT_TRUE(ended.notification.WaitForNotificationWithTimeout(absl::Seconds(10)));
  EXPECT_EQ(ended.slot.load(), 1);
  EXPECT_EQ(ended.code.load(), static_cast<int>(absl::StatusCode::kNotFound));
  ASSERT_TRUE((*stream)->WaitDone(absl::Seconds(30)));
  EXPECT_TRUE((*stream)->Finish().ok()) << (*stream)->Finish();
  const std::vector<StreamCounters> counters = (*stream)->counters();
  EXPECT_EQ(counters[0].frames, 120);
  EXPECT_EQ(counters[0].gaps, 0);
  EXPECT_EQ(counters[0].repeats, 0);
  EXPECT_GE(counters[0].reconnects, 1);
  EXPECT_TRUE(direct->CloseSession(sessions[0]).ok());
}

// The stream and then the client destroyed while a re-attach waits for its backoff, and the
// re-attach's time passing after (run under AddressSanitizer by scripts/sanitize.sh asan).
TEST(MotionClientTest, DestroyingTheClientWhileAReattachWaitsIsSafe) {
  testing::TcpProxy proxy(Environment::Get().in_process->port());
  auto client = MotionClient::Connect(ReattachingThrough(proxy, 3, absl::Milliseconds(300)));
  ASSERT_TRUE(client.ok()) << client.status();
  const std::string session = CreateSession(**client);
  SlotIndices got(1);
  auto stream = (*client)->StreamMany({session}, CollectIndices(v1::PACING_REALTIME, 0, &got));
  ASSERT_TRUE(stream.ok()) << stream.status();
  ASSERT_TRUE(got.WaitFor(0, 5));
  proxy.ResetAll();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the call is over: backoff
  EXPECT_TRUE((*stream)->Finish().ok());
  stream->reset();
  client->reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(600));  // the re-attach's time comes
  auto direct = ConnectTo(Environment::Get().in_process_address());
  EXPECT_TRUE(direct->CloseSession(session).ok());
}

// How many of this process's threads are client timers (TaskTimer names them on Linux).
int TimerThreads() {
  int n = 0;
  for (const auto& task : fs::directory_iterator("/proc/self/task")) {
    std::ifstream comm(task.path() / "comm");
    std::string name;
    if (std::getline(comm, name) && name == client::TaskTimer::kThreadName) ++n;
  }
  return n;
}

// Waits up to `limit` for the process to have `want` timer threads.
bool TimerThreadsBecome(int want, absl::Duration limit) {
  const absl::Time deadline = absl::Now() + limit;
  while (TimerThreads() != want) {
    if (absl::Now() > deadline) return false;
    absl::SleepFor(absl::Milliseconds(10));
  }
  return true;
}

// A re-attach waiting out its backoff holds nothing of the stream: once the program has dropped
// the stream and the client, the client (its channel and timer thread) is gone there and then,
// not when the backoff is over on the timer's thread, which would destroy it there.
TEST(MotionClientTest, AStreamDroppedWhileAReattachWaitsTakesItsClientWithIt) {
  testing::TcpProxy proxy(Environment::Get().in_process->port());
  const int before = TimerThreads();
  auto client = MotionClient::Connect(ReattachingThrough(proxy, 3, absl::Seconds(30)));
  ASSERT_TRUE(client.ok()) << client.status();
  EXPECT_EQ(TimerThreads(), before + 1);
  const std::string one = CreateSession(**client), many = CreateSession(**client);
  StreamOptions stream_options;
  stream_options.pacing = v1::PACING_REALTIME;
  std::atomic<int> delivered{0};
  stream_options.on_frame = [&](const ReceivedFrame&) { ++delivered; };
  absl::Notification on_done_ran;
  stream_options.on_done = [&](const absl::Status&) { on_done_ran.Notify(); };
  auto stream = (*client)->Stream(one, stream_options);
  ASSERT_TRUE(stream.ok()) << stream.status();
  SlotIndices got(1);
  auto multi = (*client)->StreamMany({many}, CollectIndices(v1::PACING_REALTIME, 0, &got));
  ASSERT_TRUE(multi.ok()) << multi.status();
  ASSERT_TRUE(got.WaitFor(0, 5));
  while (delivered < 5) absl::SleepFor(absl::Milliseconds(5));
  proxy.ResetAll();
  absl::SleepFor(absl::Milliseconds(300));  // both calls are over: 30 s of backoff begin
  EXPECT_FALSE((*stream)->WaitDone(absl::ZeroDuration()));
  stream->reset();
  EXPECT_TRUE(on_done_ran.HasBeenNotified());  // the destructor's Finish() awaited it
  multi->reset();
  client->reset();
  EXPECT_TRUE(TimerThreadsBecome(before, absl::Seconds(2)))
      << TimerThreads() << " timer threads, " << before << " before the client";
  auto direct = ConnectTo(Environment::Get().in_process_address());
  EXPECT_TRUE(direct->CloseSession(one).ok());
  EXPECT_TRUE(direct->CloseSession(many).ok());
}

// A pull reader that stops taking frames for longer than the server's stall timeout has its call
// ended by the server (DEADLINE_EXCEEDED) once the connection's flow-control window is full. Its
// stream sees that only once the reader is back (no read is outstanding while the queue is full)
// and has taken what the connection held, and then attaches again from the frame after the last
// one received: the reader gets every frame, in order. (AS_FAST_AS_READ fills the window within a
// second; REALTIME's 40 frames a second had not filled it after 45 s, so it is not tried here.)
TEST(MotionClientTest, APullReaderBackFromALongPauseGoesOnWithoutAGap) {
  auto models = std::make_unique<server::ModelRepository>();
  ASSERT_TRUE(models->Add("default", testing::WalkRunModel()).ok());
  server::ServerOptions server_options;
  server_options.listen = "127.0.0.1:0";
  server_options.stall_timeout = absl::Milliseconds(500);
  auto server = server::TdbnServer::Start(std::move(models), server_options);
  ASSERT_TRUE(server.ok()) << server.status();
  auto client = ConnectTo(absl::StrCat("127.0.0.1:", (*server)->port()));
  const std::string session = CreateSession(*client);
  StreamOptions options;
  options.pacing = v1::PACING_AS_FAST_AS_READ;
  options.queue_capacity = 16;
  auto stream = client->Stream(session, options);
  ASSERT_TRUE(stream.ok()) << stream.status();
  std::optional<ReceivedFrame> first = (*stream)->Next(absl::Seconds(10));
  ASSERT_TRUE(first.has_value());
  // Away until the server has given up on the call (well under a second in a release build).
  absl::StatusOr<v1::SessionInfo> info;
  const absl::Time give_up = absl::Now() + absl::Seconds(60);
  do {
    absl::SleepFor(absl::Milliseconds(200));
    info = client->GetSession(session);
    ASSERT_TRUE(info.ok()) << info.status();
  } while (info->attached() && absl::Now() < give_up);
  ASSERT_FALSE(info->attached()) << "the server did not end the stalled stream";
  // Every frame the server made before it ended the call, then the re-attach's.
  const int64_t made = info->next_frame();
  int64_t expected = first->frame.index() + 1, after_reattach = 0;
  while (after_reattach < 1000 && expected < made + 2000) {
    std::optional<ReceivedFrame> frame = (*stream)->Next(absl::Seconds(10));
    ASSERT_TRUE(frame.has_value()) << "at frame " << expected << ": " << (*stream)->Finish();
    ASSERT_EQ(frame->frame.index(), expected);
    ++expected;
    if ((*stream)->counters().reconnects > 0) ++after_reattach;
  }
  EXPECT_EQ(after_reattach, 1000) << "no re-attach by frame " << expected << " (" << made
                                  << " made before the server ended the call)";
  EXPECT_EQ((*stream)->counters().gaps, 0);
  EXPECT_TRUE((*stream)->Finish().ok());
  EXPECT_TRUE(client->CloseSession(session).ok());
  (*server)->Shutdown(absl::Seconds(5));
}

// A REALTIME pull reader away for 1.5 s with drop_oldest_when_full: back, it gets the newest
// frames the queue kept, not the first of the backlog, and goes on from there without a gap.
TEST(MotionClientTest, APullReaderThatDropsTheOldestGetsTheNewestFramesWhenBack) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  const std::string session = CreateSession(*client);
  StreamOptions options;
  options.pacing = v1::PACING_REALTIME;
  options.queue_capacity = 8;
  options.drop_oldest_when_full = true;
  auto stream = client->Stream(session, options);
  ASSERT_TRUE(stream.ok()) << stream.status();
  std::optional<ReceivedFrame> first = (*stream)->Next(absl::Seconds(10));
  ASSERT_TRUE(first.has_value());
  absl::SleepFor(absl::Milliseconds(1500));  // 60 frames at 40 fps
  const StreamCounters away = (*stream)->counters();
  std::optional<ReceivedFrame> back = (*stream)->Next(absl::Seconds(10));
  ASSERT_TRUE(back.has_value());
  // The queue held the 8 newest when the reader came back (a frame or two may have come since).
  EXPECT_GE(back->frame.index(), away.next_frame - 8);
  EXPECT_GE(back->frame.index(), first->frame.index() + 40);
  EXPECT_GE(away.dropped_oldest, 40);
  int64_t expected = back->frame.index() + 1;
  for (int i = 0; i < 20; ++i) {
    std::optional<ReceivedFrame> frame = (*stream)->Next(absl::Seconds(10));
    ASSERT_TRUE(frame.has_value());
    EXPECT_EQ(frame->frame.index(), expected++);
  }
  const StreamCounters counters = (*stream)->counters();
  EXPECT_EQ(counters.gaps, 0);
  EXPECT_EQ(counters.repeats, 0);
  EXPECT_EQ(counters.dropped_oldest, back->frame.index() - first->frame.index() - 1);
  EXPECT_TRUE((*stream)->Finish().ok());
  EXPECT_TRUE(client->CloseSession(session).ok());
}

TEST(TdbnLoadTest, SessionsPerStreamShareCallsWithoutGaps) {
  Environment& env = Environment::Get();
  Process load(
      {BinaryDir() + "/client/tdbn-load", "--server", env.address(), "--sessions", "60",
       "--seconds", "1.5", "--sessions-per-stream", "25", "--switch-every", "500ms", "--json"},
      env.dir);
  ASSERT_EQ(load.Wait(), 0) << load.Stdout() << load.Stderr();
  const std::string out = load.Stdout();
  EXPECT_THAT(out, HasSubstr("\"frames\":3600,"));
  EXPECT_THAT(out, HasSubstr("\"gaps\":0,"));
  EXPECT_THAT(out, HasSubstr("\"short_streams\":0,"));
  EXPECT_THAT(out, HasSubstr("\"errors\":0,"));
  EXPECT_THAT(out, HasSubstr("\"sessions_per_stream\":25}"));
}

TEST(MotionClientTest, ResumesWithoutGapOrRepeatAfterCancelledCalls) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  const std::string session = CreateSession(*client);
  StreamOptions options;
  options.pacing = v1::PACING_REALTIME;
  options.max_frames = 90;
  auto stream = client->Stream(session, options);
  ASSERT_TRUE(stream.ok());
  std::vector<v1::Frame> frames;
  while (frames.size() < 90) {
    auto f = (*stream)->Next(absl::Seconds(10));
    ASSERT_TRUE(f.has_value()) << "after " << frames.size() << " frames";
    frames.push_back(std::move(f->frame));
    if (frames.size() == 20 || frames.size() == 50) {
      (*stream)->BreakConnectionForTesting();
      v1::Control run;
      run.set_named(frames.size() == 20 ? "run" : "walk");
      ASSERT_TRUE((*stream)->SetControl(run).ok());  // sent on the next attach
    }
  }
  EXPECT_TRUE((*stream)->Finish().ok());
  const StreamCounters c = (*stream)->counters();
  EXPECT_EQ(c.reconnects, 2);
  EXPECT_EQ(c.gaps, 0);
  EXPECT_EQ(c.repeats, 0);
  for (size_t i = 0; i < frames.size(); ++i) {
    ASSERT_EQ(frames[i].index(), static_cast<int64_t>(i));
  }
  // The steering sent while reconnecting took effect.
  std::set<std::string> controls;
  for (const auto& f : frames) controls.insert(f.control().named());
  EXPECT_EQ(controls, (std::set<std::string>{"walk", "run"}));
  EXPECT_EQ(frames.back().control().named(), "walk");
}

TEST(MotionClientTest, ResumesAfterTheConnectionIsReset) {
  testing::TcpProxy proxy(Environment::Get().in_process->port());
  auto client = ConnectTo(absl::StrCat("127.0.0.1:", proxy.port()));
  const std::string session = CreateSession(*client);
  StreamOptions options;
  options.pacing = v1::PACING_REALTIME;
  options.max_frames = 80;
  std::vector<v1::Frame> frames;
  auto stream = client->Stream(session, options);
  ASSERT_TRUE(stream.ok());
  while (frames.size() < 80) {
    auto f = (*stream)->Next(absl::Seconds(10));
    ASSERT_TRUE(f.has_value()) << "after " << frames.size() << " frames";
    frames.push_back(std::move(f->frame));
    if (frames.size() == 30) proxy.ResetAll();  // TCP RST on both sides, mid-stream
  }
  EXPECT_TRUE((*stream)->Finish().ok());
  const StreamCounters c = (*stream)->counters();
  EXPECT_GE(c.reconnects, 1);
  EXPECT_GE(proxy.connections_accepted(), 2);
  EXPECT_EQ(c.gaps, 0);
  EXPECT_EQ(c.repeats, 0);
  for (size_t i = 0; i < frames.size(); ++i) ASSERT_EQ(frames[i].index(), static_cast<int64_t>(i));
}

// The network path dies silently (no reset, no close): the client's keepalive notices, and its
// re-attach on a new connection replaces the stream the server still thinks is open (same
// steering series), so the stream goes on without a gap instead of failing FAILED_PRECONDITION.
TEST(MotionClientTest, ResumesThroughAConnectionThatWentSilent) {
  testing::TcpProxy proxy(Environment::Get().in_process->port());
  const ClientOptions client_options = KeepaliveThrough(proxy);
  auto client = MotionClient::Connect(client_options);
  ASSERT_TRUE(client.ok()) << client.status();
  const std::string session = CreateSession(**client);
  StreamOptions options;
  options.pacing = v1::PACING_AS_FAST_AS_READ;
  options.max_frames = 2000;
  options.queue_capacity = 64;
  auto stream = (*client)->Stream(session, options);
  ASSERT_TRUE(stream.ok());
  std::vector<int64_t> indices;
  const auto start = std::chrono::steady_clock::now();
  while (indices.size() < 2000) {
    auto f = (*stream)->Next(absl::Seconds(30));
    ASSERT_TRUE(f.has_value()) << "after " << indices.size() << " frames: " << (*stream)->Finish();
    indices.push_back(f->frame.index());
    if (indices.size() == 100) proxy.BlackholeAll();
  }
  std::printf("silent connection: 2000 frames in %.1f s\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  EXPECT_TRUE((*stream)->Finish().ok());
  const StreamCounters c = (*stream)->counters();
  EXPECT_GE(c.reconnects, 1);
  EXPECT_EQ(c.gaps, 0);
  EXPECT_EQ(c.repeats, 0);
  for (size_t i = 0; i < indices.size(); ++i) ASSERT_EQ(indices[i], static_cast<int64_t>(i));
  ClientOptions bad = client_options;
  bad.keepalive_time = absl::Seconds(1);  // more often than the server accepts
  EXPECT_EQ(MotionClient::Connect(bad).status().code(), absl::StatusCode::kInvalidArgument);
}

// AS_FAST_AS_READ through a proxy: while the reader dawdles, the server fills the HTTP/2 window
// and four socket buffers, thousands of frames beyond what was read and far more than the 256
// it retains. After the reset the client resumes from the frame after the last one it got; the
// server makes the missing frames again, and they are the frames an unbroken stream of the same
// seed gives, bit for bit.
TEST(MotionClientTest, ResumesAnAsFastStreamFarBehindWhatWasWritten) {
  testing::TcpProxy proxy(Environment::Get().in_process->port());
  auto client = ConnectTo(absl::StrCat("127.0.0.1:", proxy.port()));
  constexpr int kFrames = 3000;
  auto stream_frames = [&](bool reset) {
    const std::string session = CreateSession(*client);
    StreamOptions options;
    options.pacing = v1::PACING_AS_FAST_AS_READ;
    options.max_frames = kFrames;
    options.queue_capacity = 64;
    std::vector<v1::Frame> frames;
    auto stream = client->Stream(session, options);
    EXPECT_TRUE(stream.ok());
    if (!stream.ok()) return frames;
    while (frames.size() < kFrames) {
      auto f = (*stream)->Next(absl::Seconds(10));
      if (!f.has_value()) break;
      frames.push_back(std::move(f->frame));
      if (reset && frames.size() == 200) {
        absl::SleepFor(absl::Milliseconds(300));  // the server writes all the connection holds
        proxy.ResetAll();
      }
    }
    const absl::Status finished = (*stream)->Finish();
    EXPECT_TRUE(finished.ok()) << (reset ? "with" : "without") << " the reset: " << finished;
    const StreamCounters c = (*stream)->counters();
    EXPECT_EQ(c.reconnects, reset ? 1 : 0);
    EXPECT_EQ(c.gaps, 0);
    EXPECT_EQ(c.repeats, 0);
    return frames;
  };
  const std::vector<v1::Frame> broken = stream_frames(true);
  const std::vector<v1::Frame> whole = stream_frames(false);
  ASSERT_EQ(broken.size(), static_cast<size_t>(kFrames));
  ASSERT_EQ(whole.size(), static_cast<size_t>(kFrames));
  for (int i = 0; i < kFrames; ++i) {
    ASSERT_EQ(broken[i].index(), i);
    ASSERT_EQ(broken[i].joint_angles_deg_size(), whole[i].joint_angles_deg_size());
    for (int j = 0; j < whole[i].joint_angles_deg_size(); ++j) {
      ASSERT_EQ(broken[i].joint_angles_deg(j), whole[i].joint_angles_deg(j))
          << "frame " << i << " angle " << j;
    }
  }
}

TEST(MotionClientTest, ClosingTheSessionEndsTheStreamWithAnError) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  const std::string session = CreateSession(*client);
  StreamOptions options;
  options.pacing = v1::PACING_REALTIME;
  std::atomic<int> delivered{0};
  options.on_frame = [&](const ReceivedFrame&) { ++delivered; };
  auto stream = client->Stream(session, options);
  ASSERT_TRUE(stream.ok());
  for (int i = 0; i < 200 && delivered < 5; ++i) absl::SleepFor(absl::Milliseconds(10));
  ASSERT_GE(delivered.load(), 5);
  ASSERT_TRUE(client->CloseSession(session).ok());
  ASSERT_TRUE((*stream)->WaitDone(absl::Seconds(5)));
  EXPECT_EQ((*stream)->Finish().code(), absl::StatusCode::kCancelled);
  EXPECT_EQ((*stream)->counters().reconnects, 0);
}

TEST(MotionClientTest, SessionStateStatsAndUnarySteering) {
  auto client = ConnectTo(Environment::Get().in_process_address());
  const std::string session = CreateSession(*client);
  StreamOptions options;
  options.pacing = v1::PACING_REALTIME;
  options.max_frames = 30;
  auto stream = client->Stream(session, options);
  ASSERT_TRUE(stream.ok());
  std::vector<v1::Frame> frames;
  int64_t applies_from = -1;
  while (frames.size() < 30) {
    auto f = (*stream)->Next(absl::Seconds(10));
    ASSERT_TRUE(f.has_value());
    frames.push_back(std::move(f->frame));
    if (frames.size() == 10) {
      v1::Control gait;
      gait.set_gait(1.0f);
      auto applied = client->UpdateControl(session, gait);  // from another "connection"
      ASSERT_TRUE(applied.ok()) << applied.status();
      applies_from = *applied;
      auto state = client->GetSession(session);
      ASSERT_TRUE(state.ok()) << state.status();
      EXPECT_TRUE(state->attached());
      EXPECT_GE(state->next_frame(), 10);
      auto stats = client->GetStats();
      ASSERT_TRUE(stats.ok()) << stats.status();
      EXPECT_GE(stats->attached_sessions(), 1);
    }
  }
  ASSERT_TRUE((*stream)->Finish().ok());
  ASSERT_GE(applies_from, 10);
  ASSERT_LT(applies_from, 30);
  for (const v1::Frame& f : frames) {
    EXPECT_EQ(f.control().has_gait(), f.index() >= applies_from) << f.index();
  }
  EXPECT_EQ(client->GetSession("no-such-session").status().code(), absl::StatusCode::kNotFound);
}

TEST(MotionClientTest, TlsWithCaFileAndBearerToken) {
  Environment& env = Environment::Get();
  const fs::path key = env.dir / "server.key", cert = env.dir / "server.pem";
  const std::string command = absl::StrCat(
      "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost -addext "
      "subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout ",
      key.string(), " -out ", cert.string(), " >/dev/null 2>&1");
  if (std::system(command.c_str()) != 0) GTEST_SKIP() << "openssl could not make a certificate";
  auto models = std::make_unique<server::ModelRepository>();
  ASSERT_TRUE(models->Add("default", testing::WalkRunModel()).ok());
  server::ServerOptions options;
  options.listen = "127.0.0.1:0";
  options.tls_cert_pem = *util::ReadFile(cert.string());
  options.tls_key_pem = *util::ReadFile(key.string());
  options.auth_token = "s3cret";
  auto server = server::TdbnServer::Start(std::move(models), options);
  ASSERT_TRUE(server.ok()) << server.status();
  ClientOptions client_options;
  client_options.target = absl::StrCat("127.0.0.1:", (*server)->port());
  client_options.tls_ca_file = cert.string();
  client_options.rpc_timeout = absl::Seconds(3);

  client_options.token = "s3cret";
  auto good = MotionClient::Connect(client_options);
  ASSERT_TRUE(good.ok());
  auto listed = (*good)->ListModels();
  EXPECT_TRUE(listed.ok()) << listed.status();
  const std::string session = CreateSession(**good);
  StreamOptions stream_options;
  stream_options.max_frames = 10;
  stream_options.pacing = v1::PACING_AS_FAST_AS_READ;
  auto stream = (*good)->Stream(session, stream_options);
  ASSERT_TRUE(stream.ok());
  EXPECT_TRUE((*stream)->WaitDone(absl::Seconds(10)));
  EXPECT_TRUE((*stream)->Finish().ok());
  EXPECT_EQ((*stream)->counters().frames, 10);

  client_options.token = "wrong";
  auto wrong = MotionClient::Connect(client_options);
  EXPECT_EQ((*wrong)->ListModels().status().code(), absl::StatusCode::kUnauthenticated);
  client_options.token = "";
  auto none = MotionClient::Connect(client_options);
  EXPECT_EQ((*none)->ListModels().status().code(), absl::StatusCode::kUnauthenticated);
  client_options.token = "s3cret";
  client_options.tls_ca_file = "";  // plaintext to a TLS port
  client_options.rpc_timeout = absl::Seconds(1);
  auto plain = MotionClient::Connect(client_options);
  EXPECT_FALSE((*plain)->ListModels().ok());
  (*server)->Shutdown(absl::Seconds(1));
}

// ---------------------------------------------------------------------------------------------
// The binaries.

std::string ClientBinary() { return BinaryDir() + "/client/tdbn-client"; }

TEST(TdbnClientCliTest, HealthExitCodes) {
  Environment& env = Environment::Get();
  Process up({ClientBinary(), "health", "--server", env.address()}, env.dir);
  EXPECT_EQ(up.Wait(), 0) << up.Stderr();
  EXPECT_THAT(up.Stdout(), HasSubstr("SERVING"));
  Process down({ClientBinary(), "health", "--server", "127.0.0.1:1", "--timeout", "1s"}, env.dir);
  EXPECT_EQ(down.Wait(), 1);
  Process usage({ClientBinary(), "frobnicate"}, env.dir);
  EXPECT_EQ(usage.Wait(), 2);
}

// The Docker HEALTHCHECK path: the real tdbn-server binary, up then stopped.
TEST(TdbnClientCliTest, HealthAgainstTheServerBinary) {
  Environment& env = Environment::Get();
  const fs::path models = env.dir / "models";
  fs::create_directories(models);
  ASSERT_TRUE(
      io::WriteModelFile(*testing::WalkRunModel(), (models / "default.tdbn").string()).ok());
  Process server(
      {BinaryDir() + "/server/tdbn-server", "--models", models.string(), "--listen", "127.0.0.1:0"},
      env.dir);
  const int port = testing::WaitForListeningPort(server);
  ASSERT_NE(port, 0) << server.Stderr();
  const std::string address = absl::StrCat("127.0.0.1:", port);
  Process up({ClientBinary(), "health", "--server=" + address}, env.dir);
  EXPECT_EQ(up.Wait(), 0) << up.Stdout() << up.Stderr();
  Process models_table({ClientBinary(), "models", "--server=" + address}, env.dir);
  EXPECT_EQ(models_table.Wait(), 0);
  EXPECT_THAT(models_table.Stdout(), HasSubstr("default"));
  server.Signal(SIGTERM);
  EXPECT_EQ(server.Wait(std::chrono::seconds(15)), 0) << server.Stderr();
  Process down({ClientBinary(), "health", "--server=" + address, "--timeout=1s"}, env.dir);
  EXPECT_EQ(down.Wait(), 1);
}

TEST(TdbnClientCliTest, ModelsTable) {
  Environment& env = Environment::Get();
  Process models({ClientBinary(), "models", "--server", env.address()}, env.dir);
  ASSERT_EQ(models.Wait(), 0) << models.Stderr();
  EXPECT_THAT(models.Stdout(), HasSubstr("default"));
  EXPECT_THAT(models.Stdout(), HasSubstr("walk,run"));
  EXPECT_THAT(models.Stdout(), HasSubstr("59"));
}

std::vector<std::vector<std::string>> ReadCsv(const fs::path& path) {
  std::vector<std::vector<std::string>> rows;
  for (absl::string_view line :
       absl::StrSplit(util::ReadFile(path).value_or(""), '\n', absl::SkipEmpty())) {
    rows.push_back(absl::StrSplit(line, ','));
  }
  return rows;
}

TEST(TdbnClientCliTest, StreamWritesBvhAndCsvThatReadBack) {
  Environment& env = Environment::Get();
  const fs::path bvh = env.dir / "out.bvh", csv = env.dir / "out.csv";
  Process stream({ClientBinary(), "stream", "--server", env.address(), "--model", "default",
                  "--seconds", "2", "--control", "0s:walk,1s:run", "--pacing", "realtime", "--seed",
                  "5", "--bvh", bvh.string(), "--csv", csv.string()},
                 env.dir);
  ASSERT_EQ(stream.Wait(), 0) << stream.Stderr();
  std::printf("%s", stream.Stdout().c_str());  // the summary, for the log
  EXPECT_THAT(stream.Stdout(), HasSubstr("80 frames"));
  EXPECT_THAT(stream.Stdout(), HasSubstr("gaps 0  repeats 0"));

  auto clip = mocap::ReadBvhFile(bvh.string());
  ASSERT_TRUE(clip.ok()) << clip.status();
  EXPECT_EQ(clip->frames.rows(), 80);
  EXPECT_NEAR(clip->frame_time, 1.0 / 40, 1e-6);
  const auto& skeleton = testing::WalkRunModel()->skeleton;
  ASSERT_EQ(clip->joints.size(), skeleton.bones.size());
  for (size_t j = 0; j < clip->joints.size(); ++j)
    EXPECT_EQ(clip->joints[j].name, skeleton.bones[j].name);

  auto rows = ReadCsv(csv);
  ASSERT_EQ(rows.size(), 81u);
  EXPECT_EQ(rows[0][0], "index");
  EXPECT_EQ(rows[0].size(), 3u + 59u + 4u);  // + root position and heading
  std::vector<std::string> controls;
  for (size_t i = 1; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i][0], std::to_string(i - 1));
    if (controls.empty() || controls.back() != rows[i][2]) controls.push_back(rows[i][2]);
  }
  EXPECT_EQ(controls, (std::vector<std::string>{"walk", "run"}));
  EXPECT_EQ(rows[1][2], "walk");
  EXPECT_EQ(rows.back()[2], "run");
  // The switch for 1 s is scheduled on the server for frame 40 and lands there.
  int first_run = 0;
  while (rows[first_run + 1][2] != "run") ++first_run;
  EXPECT_EQ(first_run, 40);
}

// The renderer streams a session it was given; another process steers it by id, as a game's
// logic server would; `session` and `stats` show it from a third.
TEST(TdbnClientCliTest, SteerASessionAnotherProcessStreams) {
  Environment& env = Environment::Get();
  auto client = ConnectTo(env.address());
  const std::string session = CreateSession(*client);
  const fs::path csv = env.dir / "steered.csv";
  Process stream({ClientBinary(), "stream", "--server", env.address(), "--session", session,
                  "--seconds", "3", "--pacing", "realtime", "--csv", csv.string()},
                 env.dir);
  // Wait until it streams.
  for (int i = 0; i < 200; ++i) {
    auto info = client->GetSession(session);
    ASSERT_TRUE(info.ok()) << info.status();
    if (info->attached() && info->next_frame() > 10) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  Process steer({ClientBinary(), "steer", "--server", env.address(), "--session", session, "run"},
                env.dir);
  ASSERT_EQ(steer.Wait(), 0) << steer.Stderr();
  int64_t applies = -1;
  {
    const std::string out = steer.Stdout();
    const size_t at = out.find("run from frame ");
    ASSERT_NE(at, std::string::npos) << out;
    applies = std::stoll(out.substr(at + 15));
  }
  Process later({ClientBinary(), "steer", "--server", env.address(), "--session", session,
                 "--at_frame", std::to_string(applies + 20), "gait", "0.5"},
                env.dir);
  ASSERT_EQ(later.Wait(), 0) << later.Stderr();
  EXPECT_THAT(later.Stdout(), HasSubstr(absl::StrCat("from frame ", applies + 20)));
  Process info({ClientBinary(), "session", "--server", env.address(), "--session", session},
               env.dir);
  ASSERT_EQ(info.Wait(), 0) << info.Stderr();
  EXPECT_THAT(info.Stdout(), HasSubstr("attached           yes"));
  EXPECT_THAT(info.Stdout(), HasSubstr("model              default"));
  Process stats({ClientBinary(), "stats", "--server", env.address()}, env.dir);
  ASSERT_EQ(stats.Wait(), 0) << stats.Stderr();
  EXPECT_THAT(stats.Stdout(), HasSubstr(session));
  // Mistakes are refused before anything is sent.
  Process typo({ClientBinary(), "steer", "--server", env.address(), "--session", session, "rnu"},
               env.dir);
  EXPECT_EQ(typo.Wait(), 2);
  EXPECT_THAT(typo.Stderr(), HasSubstr("rnu"));
  Process unknown(
      {ClientBinary(), "steer", "--server", env.address(), "--session", "no-such", "run"}, env.dir);
  EXPECT_EQ(unknown.Wait(), 1);
  EXPECT_THAT(unknown.Stderr(), HasSubstr("NOT_FOUND"));
  Process seeded(
      {ClientBinary(), "stream", "--server", env.address(), "--session", session, "--seed", "3"},
      env.dir);
  EXPECT_EQ(seeded.Wait(), 2);

  ASSERT_EQ(stream.Wait(), 0) << stream.Stderr();
  EXPECT_THAT(stream.Stderr(), HasSubstr(absl::StrCat("session ", session)));
  auto rows = ReadCsv(csv);
  ASSERT_EQ(rows.size(), 121u);
  const int64_t first = std::stoll(rows[1][0]);
  for (size_t i = 1; i < rows.size(); ++i) {
    const int64_t index = std::stoll(rows[i][0]);
    ASSERT_EQ(index, first + static_cast<int64_t>(i) - 1);
    const char* expected = index < applies ? "walk" : index < applies + 20 ? "run" : "gait=0.5";
    EXPECT_EQ(rows[i][2], expected) << index;
  }
  // The stream left the session it was given open.
  auto after = client->GetSession(session);
  ASSERT_TRUE(after.ok()) << after.status();
  EXPECT_FALSE(after->attached());
  EXPECT_TRUE(client->CloseSession(session).ok());
}

// With the schedule sent ahead for exact frames, the pacing changes only when frames arrive: one
// seed and one schedule give the same CSV, row for row, streamed in real time and as fast as read
// (where the server generates far ahead of the reader, so switches sent on arrival landed late).
TEST(TdbnClientCliTest, OneScheduleGivesTheSameMotionWithEitherPacing) {
  Environment& env = Environment::Get();
  std::vector<std::vector<std::vector<std::string>>> runs;
  for (const char* pacing : {"realtime", "fast"}) {
    const fs::path csv = env.dir / absl::StrCat("schedule_", pacing, ".csv");
    Process stream(
        {ClientBinary(), "stream", "--server", env.address(), "--seconds", "2", "--control",
         "0s:walk,0.5s:run,1.25s:walk", "--pacing", pacing, "--seed", "9", "--csv", csv.string()},
        env.dir);
    ASSERT_EQ(stream.Wait(), 0) << stream.Stderr();
    runs.push_back(ReadCsv(csv));
  }
  ASSERT_EQ(runs[0].size(), 81u);
  ASSERT_EQ(runs[1].size(), 81u);
  for (size_t i = 1; i < runs[0].size(); ++i) {
    const int index = static_cast<int>(i) - 1;
    EXPECT_EQ(runs[0][i][2], index >= 20 && index < 50 ? "run" : "walk") << "frame " << index;
    ASSERT_EQ(runs[0][i], runs[1][i]) << "frame " << index;
  }
}

TEST(TdbnClientCliTest, FastPacingStreamsEverythingQuickly) {
  Environment& env = Environment::Get();
  const fs::path csv = env.dir / "fast.csv";
  const auto start = std::chrono::steady_clock::now();
  Process stream({ClientBinary(), "stream", "--server", env.address(), "--seconds", "30",
                  "--pacing", "fast", "--csv", csv.string()},
                 env.dir);
  ASSERT_EQ(stream.Wait(), 0) << stream.Stderr();
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(15));
  EXPECT_THAT(stream.Stdout(), HasSubstr("1200 frames"));
  EXPECT_EQ(ReadCsv(csv).size(), 1201u);
}

TEST(TdbnClientCliTest, BadArgumentsAreUsageErrorsAndWriteNothing) {
  Environment& env = Environment::Get();
  const fs::path csv = env.dir / "never.csv";
  Process bad({ClientBinary(), "stream", "--server", env.address(), "--control", "4s:run,2s:walk",
               "--csv", csv.string()},
              env.dir);
  EXPECT_EQ(bad.Wait(), 2);
  EXPECT_THAT(bad.Stderr(), HasSubstr("does not increase"));
  // A control the model lacks is refused before the session is made, not when its time comes.
  Process typo({ClientBinary(), "stream", "--server", env.address(), "--control", "0s:walk,1s:rnu",
                "--csv", csv.string()},
               env.dir);
  EXPECT_EQ(typo.Wait(), 2);
  EXPECT_THAT(typo.Stderr(), HasSubstr("at 1s: unknown control 'rnu'; the model has: walk, run"));
  // Two entries on one frame: the first was dropped without a word.
  Process same_frame({ClientBinary(), "stream", "--server", env.address(), "--control",
                      "0s:walk,10ms:run", "--csv", csv.string()},
                     env.dir);
  EXPECT_EQ(same_frame.Wait(), 2);
  EXPECT_THAT(same_frame.Stderr(), HasSubstr("entries 1 (0s) and 2 (0.01s) both land on frame 0"));
  Process pacing({ClientBinary(), "stream", "--server", env.address(), "--pacing", "warp"},
                 env.dir);
  EXPECT_EQ(pacing.Wait(), 2);
  Process model({ClientBinary(), "stream", "--server", env.address(), "--model", "nope", "--csv",
                 csv.string()},
                env.dir);
  EXPECT_EQ(model.Wait(), 1);
  EXPECT_THAT(model.Stderr(), HasSubstr("NOT_FOUND"));
  EXPECT_FALSE(fs::exists(csv));
}

TEST(TdbnClientCliTest, InteractiveSteeringThroughAPipe) {
  Environment& env = Environment::Get();
  const fs::path csv = env.dir / "interactive.csv";
  Process stream({ClientBinary(), "stream", "--server", env.address(), "--interactive", "--seconds",
                  "0", "--control", "0s:walk", "--csv", csv.string()},
                 env.dir, testing::SubprocessOptions::StdinPipe());
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  stream.Write("run\n");
  stream.Write("bogus command here\n");
  stream.Write("rnu\n");  // a control the model lacks: refused, and the stream goes on
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  stream.Write("quit\n");
  ASSERT_EQ(stream.Wait(std::chrono::seconds(20)), 0) << stream.Stderr();
  EXPECT_THAT(stream.Stderr(), HasSubstr("> control run"));
  EXPECT_THAT(stream.Stderr(), HasSubstr("unknown command"));
  EXPECT_THAT(stream.Stderr(), HasSubstr("? unknown control 'rnu'"));
  EXPECT_THAT(stream.Stderr(), Not(HasSubstr("INVALID_ARGUMENT")));
  auto rows = ReadCsv(csv);
  ASSERT_GT(rows.size(), 40u);  // ~1.6 s at 40 fps
  EXPECT_EQ(rows[1][2], "walk");
  EXPECT_EQ(rows.back()[2], "run");
}

TEST(TdbnClientCliTest, InteractiveEofQuits) {
  Environment& env = Environment::Get();
  Process stream(
      {ClientBinary(), "stream", "--server", env.address(), "--interactive", "--seconds", "0"},
      env.dir, testing::SubprocessOptions::StdinPipe());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  stream.CloseStdin();
  EXPECT_EQ(stream.Wait(std::chrono::seconds(20)), 0) << stream.Stderr();
  EXPECT_THAT(stream.Stdout(), HasSubstr("frames"));
}

// Waits until `session` is attached and has made more than `frames` frames.
void WaitUntilStreamed(MotionClient& client, const std::string& session, int64_t frames = 10) {
  for (int i = 0; i < 500; ++i) {
    auto info = client.GetSession(session);
    ASSERT_TRUE(info.ok()) << info.status();
    if (info->attached() && info->next_frame() > frames) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  FAIL() << "session " << session << " was not streamed";
}

// The id a `tdbn-client stream` prints first ("session ID" on stderr), once it has.
std::string StreamedSessionId(Process& stream) {
  for (int i = 0; i < 500; ++i) {
    const std::string err = stream.Stderr();
    if (const size_t at = err.find("session "); at != std::string::npos) {
      const size_t end = err.find('\n', at);
      if (end != std::string::npos) return err.substr(at + 8, end - at - 8);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return "";
}

int OpenSessions(MotionClient& client) {
  auto stats = client.GetStats();
  EXPECT_TRUE(stats.ok()) << stats.status();
  return stats.ok() ? stats->sessions() : -1;
}

// A stream that fails midway (here its session is closed under it) wrote what it had: the good
// files from an earlier run were replaced by a part of a motion, with exit 1.
TEST(TdbnClientCliTest, AFailedStreamLeavesExistingOutputsAlone) {
  Environment& env = Environment::Get();
  const fs::path csv = env.dir / "kept.csv", bvh = env.dir / "kept.bvh";
  ASSERT_TRUE(util::WriteFileAtomically(csv.string(), "good csv\n").ok());
  ASSERT_TRUE(util::WriteFileAtomically(bvh.string(), "good bvh\n").ok());
  auto client = ConnectTo(env.address());
  const std::string session = CreateSession(*client);
  Process stream({ClientBinary(), "stream", "--server", env.address(), "--session", session,
                  "--seconds", "20", "--csv", csv.string(), "--bvh", bvh.string()},
                 env.dir);
  WaitUntilStreamed(*client, session);
  ASSERT_TRUE(client->CloseSession(session).ok());
  EXPECT_EQ(stream.Wait(std::chrono::seconds(20)), 1) << stream.Stderr();
  EXPECT_THAT(stream.Stderr(), HasSubstr("not written: " + csv.string() + ", " + bvh.string()));
  EXPECT_THAT(stream.Stdout(), HasSubstr("frames"));  // the summary still says what came
  EXPECT_EQ(util::ReadFile(csv.string()).value_or(""), "good csv\n");
  EXPECT_EQ(util::ReadFile(bvh.string()).value_or(""), "good bvh\n");
}

// --session of a session someone else streams: the schedule went out with UpdateControl before
// the attach failed, steering the other client's stream, and the outputs were emptied.
TEST(TdbnClientCliTest, ASessionStreamedElsewhereIsRefusedBeforeAnythingIsSent) {
  Environment& env = Environment::Get();
  const fs::path csv = env.dir / "other.csv";
  ASSERT_TRUE(util::WriteFileAtomically(csv.string(), "good csv\n").ok());
  auto client = ConnectTo(env.address());
  const std::string session = CreateSession(*client);
  auto other = RealtimeStream(*client, session, 400);
  ASSERT_TRUE(other.ok()) << other.status();
  WaitUntilStreamed(*client, session, 2);
  Process stream({ClientBinary(), "stream", "--server", env.address(), "--session", session,
                  "--control", "2s:run", "--seconds", "2", "--csv", csv.string()},
                 env.dir);
  EXPECT_EQ(stream.Wait(), 1) << stream.Stderr();
  EXPECT_THAT(stream.Stderr(), HasSubstr("FAILED_PRECONDITION"));
  EXPECT_THAT(stream.Stderr(), HasSubstr("streamed by another client; nothing was sent"));
  auto info = client->GetSession(session);
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(info->scheduled_changes(), 0);
  EXPECT_EQ(ControlToString(info->control()), "walk");
  EXPECT_EQ(util::ReadFile(csv.string()).value_or(""), "good csv\n");
  (*other)->Finish().IgnoreError();
  EXPECT_TRUE(client->CloseSession(session).ok());
}

// `--seconds 0.01` rounded to 0 frames, which the stream takes for "no limit": it streamed
// forever (with --pacing fast until the memory ran out).
TEST(TdbnClientCliTest, SecondsThatRoundToNoFrameAreRefused) {
  Environment& env = Environment::Get();
  auto client = ConnectTo(env.address());
  const int before = OpenSessions(*client);
  Process tiny({ClientBinary(), "stream", "--server", env.address(), "--seconds", "0.01",
                "--pacing", "fast"},
               env.dir);
  EXPECT_EQ(tiny.Wait(std::chrono::seconds(20)), 2) << tiny.Stderr();
  EXPECT_THAT(tiny.Stderr(), HasSubstr("--seconds 0.01 is less than one frame at 40 fps"));
  // One frame is enough.
  Process one({ClientBinary(), "stream", "--server", env.address(), "--seconds", "0.025",
               "--pacing", "fast"},
              env.dir);
  EXPECT_EQ(one.Wait(std::chrono::seconds(20)), 0) << one.Stderr();
  EXPECT_THAT(one.Stdout(), HasSubstr(": 1 frames"));
  // Frames kept for --csv are bounded: an hour of motion at most.
  Process long_export({ClientBinary(), "stream", "--server", env.address(), "--seconds", "3601",
                       "--csv", (env.dir / "long.csv").string()},
                      env.dir);
  EXPECT_EQ(long_export.Wait(), 2);
  EXPECT_THAT(long_export.Stderr(), HasSubstr("at most 3600"));
  EXPECT_EQ(OpenSessions(*client), before);
}

// A destination that cannot be written is found before streaming, not after it.
TEST(TdbnClientCliTest, UnwritableOutputsAreRefusedBeforeStreaming) {
  Environment& env = Environment::Get();
  auto client = ConnectTo(env.address());
  const int before = OpenSessions(*client);
  const auto start = std::chrono::steady_clock::now();
  Process missing({ClientBinary(), "stream", "--server", env.address(), "--seconds", "2", "--csv",
                   "/nonexistent/out.csv"},
                  env.dir);
  EXPECT_EQ(missing.Wait(), 2) << missing.Stderr();
  EXPECT_THAT(missing.Stderr(),
              HasSubstr("--csv /nonexistent/out.csv: directory /nonexistent does not exist"));
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(1500));
  Process directory({ClientBinary(), "stream", "--server", env.address(), "--seconds", "2", "--bvh",
                     env.dir.string()},
                    env.dir);
  EXPECT_EQ(directory.Wait(), 2);
  EXPECT_THAT(directory.Stderr(), HasSubstr("is a directory"));
  const fs::path file = env.dir / "a_file";
  ASSERT_TRUE(util::WriteFileAtomically(file.string(), "x").ok());
  Process under_file({ClientBinary(), "stream", "--server", env.address(), "--seconds", "2",
                      "--csv", (file / "out.csv").string()},
                     env.dir);
  EXPECT_EQ(under_file.Wait(), 2);
  EXPECT_THAT(under_file.Stderr(), HasSubstr("is not a directory"));
  EXPECT_EQ(OpenSessions(*client), before);
}

// A schedule the client could not know to be wrong left the session it created open on the
// server (here the 1,025th pending change, RESOURCE_EXHAUSTED).
TEST(TdbnClientCliTest, ASessionItMadeIsClosedWhenTheScheduleIsRefused) {
  Environment& env = Environment::Get();
  auto client = ConnectTo(env.address());
  const int before = OpenSessions(*client);
  std::string schedule = "0s:walk";
  for (int i = 1; i <= 1030; ++i) absl::StrAppend(&schedule, ",", i, "s:", i % 2 ? "run" : "walk");
  Process stream({ClientBinary(), "stream", "--server", env.address(), "--seconds", "2",
                  "--control", schedule},
                 env.dir);
  EXPECT_EQ(stream.Wait(), 1) << stream.Stderr();
  EXPECT_THAT(stream.Stderr(), HasSubstr("RESOURCE_EXHAUSTED"));
  EXPECT_EQ(OpenSessions(*client), before);
  // A time whose frame does not fit is refused before a session is made.
  Process huge(
      {ClientBinary(), "stream", "--server", env.address(), "--control", "0s:walk,1e300s:run"},
      env.dir);
  EXPECT_EQ(huge.Wait(), 2);
  EXPECT_THAT(huge.Stderr(), HasSubstr("entry 2 (1e+300s): its frame does not fit"));
  EXPECT_EQ(OpenSessions(*client), before);
}

// Ctrl-C killed the client with its session open and no summary; now it ends the stream, closes
// the session, prints the summary and writes nothing (as a failed stream), exit 128 + signal.
TEST(TdbnClientCliTest, SigintAndSigtermEndTheStreamAndCloseTheSession) {
  Environment& env = Environment::Get();
  auto client = ConnectTo(env.address());
  for (const int sig : {SIGINT, SIGTERM}) {
    const fs::path csv = env.dir / absl::StrCat("signalled_", sig, ".csv");
    Process stream({ClientBinary(), "stream", "--server", env.address(), "--seconds", "30",
                    "--interactive", "--csv", csv.string()},
                   env.dir, testing::SubprocessOptions::StdinPipe());
    const std::string session = StreamedSessionId(stream);
    ASSERT_FALSE(session.empty()) << stream.Stderr();
    WaitUntilStreamed(*client, session);
    stream.Signal(sig);
    EXPECT_EQ(stream.Wait(std::chrono::seconds(20)), 128 + sig) << stream.Stderr();
    EXPECT_THAT(stream.Stdout(), HasSubstr("session " + session + ": "));
    EXPECT_THAT(stream.Stdout(), HasSubstr("gaps 0  repeats 0"));
    EXPECT_THAT(stream.Stderr(), HasSubstr("stream ended early"));
    EXPECT_EQ(client->GetSession(session).status().code(), absl::StatusCode::kNotFound);
    EXPECT_FALSE(fs::exists(csv));
  }
}

// What the client let through but the server refused ended the whole stream with
// INVALID_ARGUMENT: weights above 1, perturbation delays beyond 10,000 frames; and
// `perturb left_leg 0 0` was sent as the default delay and duration.
TEST(TdbnClientCliTest, InteractiveInputTheServerWouldRefuseKeepsTheStream) {
  Environment& env = Environment::Get();
  const fs::path csv = env.dir / "refused.csv";
  Process stream({ClientBinary(), "stream", "--server", env.address(), "--interactive", "--seconds",
                  "0", "--control", "0s:walk", "--csv", csv.string()},
                 env.dir, testing::SubprocessOptions::StdinPipe());
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  stream.Write("mix walk=1e30\n");
  stream.Write("walk=2\n");
  stream.Write("perturb left_leg 20000\n");
  stream.Write("perturb left_leg 22 200000\n");
  stream.Write("perturb left_leg 0 0\n");
  stream.Write("perturb left_leg 9999\n");  // in range, longer than the seed clip
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  stream.Write("run\n");
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  stream.Write("quit\n");
  ASSERT_EQ(stream.Wait(std::chrono::seconds(20)), 0) << stream.Stderr();
  const std::string err = stream.Stderr();
  EXPECT_THAT(err, HasSubstr("? bad weight of 'walk': 1e+30 is outside [0, 1]"));
  EXPECT_THAT(err, HasSubstr("? bad weight of 'walk': 2 is outside [0, 1]"));
  EXPECT_THAT(err, HasSubstr("? bad delay '20000': expected frames in [1, 10000]"));
  EXPECT_THAT(err, HasSubstr("? bad duration '200000'"));
  EXPECT_THAT(err, HasSubstr("? bad delay '0'"));
  EXPECT_THAT(err, HasSubstr("the seed clip's length"));
  EXPECT_THAT(err, Not(HasSubstr("delay 22 for 40")));
  EXPECT_THAT(err, Not(HasSubstr("INVALID_ARGUMENT")));
  EXPECT_THAT(err, HasSubstr("> control run"));
  auto rows = ReadCsv(csv);
  ASSERT_GT(rows.size(), 40u);
  EXPECT_EQ(rows.back()[2], "run");
}

TEST(TdbnLoadTest, ShortRunHasNoGapsOrErrors) {
  Environment& env = Environment::Get();
  Process load({BinaryDir() + "/client/tdbn-load", "--server", env.address(), "--sessions", "50",
                "--seconds", "1.5", "--pacing", "realtime", "--switch-every", "500ms", "--json"},
               env.dir);
  ASSERT_EQ(load.Wait(), 0) << load.Stdout() << load.Stderr();
  const std::string out = load.Stdout();
  EXPECT_THAT(out, HasSubstr("\"frames\":3000,"));
  EXPECT_THAT(out, HasSubstr("\"gaps\":0,"));
  EXPECT_THAT(out, HasSubstr("\"repeats\":0,"));
  EXPECT_THAT(out, HasSubstr("\"errors\":0,"));
  const size_t at = out.find("\"switches\":");
  ASSERT_NE(at, std::string::npos);
  EXPECT_GE(std::atoi(out.c_str() + at + 11), 2);
}

// Measurement, not a check: --gtest_also_run_disabled_tests --gtest_filter=*Figures with
// TDBN_LOAD_ARGS="--sessions 2000 --seconds 10" prints tdbn-load's report against this server.
TEST(TdbnLoadTest, DISABLED_Figures) {
  Environment& env = Environment::Get();
  std::vector<std::string> argv = {BinaryDir() + "/client/tdbn-load", "--server", env.address()};
  const char* extra = std::getenv("TDBN_LOAD_ARGS");
  for (absl::string_view a : absl::StrSplit(extra ? extra : "", ' ', absl::SkipEmpty())) {
    argv.emplace_back(a);
  }
  Process load(argv, env.dir);
  const int code = load.Wait(std::chrono::seconds(600));
  std::printf("%s%s", load.Stdout().c_str(), load.Stderr().c_str());
  EXPECT_EQ(code, 0);
}

}  // namespace
}  // namespace tdbn
