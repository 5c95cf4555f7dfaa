// Faults of whole processes, against the real tdbn-server (and tdbn-client, tdbn-train) binaries:
// a client killed mid-stream, a client that stops reading, SIGTERM with 100 open streams, bad
// model files among good ones at start, and a full disk while writing a model.
#include <signal.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "client/motion_client.h"
#include "core/io/model_file.h"
#include "core/util/file.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/common/subprocess.h"
#include "tests/common/test_model.h"
#include "tests/faults/fault_util.h"

namespace tdbn::testing {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;
using std::chrono::seconds;

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

v1::GetStatsResponse Stats(Stub* stub) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::GetStatsResponse stats;
  EXPECT_TRUE(stub->GetStats(&ctx, {}, &stats).ok());
  return stats;
}

// `n` sessions streamed AS_FAST_AS_READ by clients that never read, over one connection without
// BDP probing: gRPC then keeps the flow-control window at what the client reads, so a client that
// reads nothing takes at most that (with probing the transport keeps accepting data into its own
// memory whether the application reads or not).
struct StalledReaders {
  std::unique_ptr<Stub> stub;
  std::vector<std::string> ids;
  std::vector<std::unique_ptr<grpc::ClientContext>> contexts;
  std::vector<std::unique_ptr<Stream>> streams;
};

bool OpenStalledReaders(const ServerProcess& server, Stub* control, int n, StalledReaders* out) {
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  out->stub = v1::MotionService::NewStub(
      grpc::CreateCustomChannel(server.address(), grpc::InsecureChannelCredentials(), args));
  for (int i = 0; i < n; ++i) {
    out->ids.push_back(CreateSession(control));
    out->contexts.push_back(std::make_unique<grpc::ClientContext>());
    SetDeadline(out->contexts.back().get(), seconds(30));
    out->streams.push_back(out->stub->StreamMotion(out->contexts.back().get()));
    if (!Attach(out->streams.back().get(), out->ids.back(), v1::PACING_AS_FAST_AS_READ)) {
      return false;
    }
  }
  return true;
}

// The real tdbn-client is SIGKILLed while streaming: the server notices the dead connection,
// keeps the session resumable from where it stopped, and evicts it once it has been idle for the
// TTL.
TEST(ClientKilledTest, SessionStaysResumableThenIsEvictedAfterTheTtl) {
  TempDir dir;
  WriteTestModel(dir.path() / "models");
  ServerProcess server(dir.path() / "models", dir.path(), {"--idle_ttl=1500ms"});
  ASSERT_NE(server.port(), 0) << server.process().Stderr();
  auto stub = Connect(server.port());
  const fs::path csv = dir.path() / "killed.csv";
  Subprocess client(
      {BinaryDir() + "/client/tdbn-client", "stream", "--server", server.address(), "--model",
       "default", "--seconds", "60", "--pacing", "realtime", "--csv", csv.string()},
      dir.path());
  std::string id;
  ASSERT_TRUE(WaitFor(
      [&] {
        const v1::GetStatsResponse stats = Stats(stub.get());
        if (stats.streams_size() != 1 || stats.streams(0).frames_sent() < 40) return false;
        id = stats.streams(0).session_id();
        return true;
      },
      seconds(15)))
      << client.Stderr();
  client.Signal(SIGKILL);
  ASSERT_EQ(client.Wait(seconds(10)), 128 + SIGKILL);

  v1::SessionInfo info;
  ASSERT_TRUE(WaitFor([&] { return GetSession(stub.get(), id, &info).ok() && !info.attached(); },
                      seconds(5)))
      << "the server did not notice the killed client";
  const int64_t next = info.next_frame();
  EXPECT_GE(next, 40);
  EXPECT_LT(info.retained_from(), next);
  EXPECT_FALSE(fs::exists(csv)) << "a killed client left a partial output file";

  {  // Resume from the next frame: no gap, no repeat.
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    auto stream = stub->StreamMotion(&ctx);
    v1::Attached attached;
    ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_AS_FAST_AS_READ, next, &attached));
    EXPECT_EQ(attached.first_frame(), next);
    const std::vector<v1::Frame> frames = ReadFrames(stream.get(), 40);
    ASSERT_GE(frames.size(), 40u);
    for (size_t i = 0; i < frames.size(); ++i) {
      ASSERT_EQ(frames[i].index(), next + static_cast<int64_t>(i));
    }
    ctx.TryCancel();
    Drain(stream.get());
  }
  // Left alone, the session is evicted after the TTL (1.5 s; eviction runs every TTL/4).
  const auto detached = Clock::now();
  ASSERT_TRUE(WaitFor(
      [&] { return GetSession(stub.get(), id, &info).error_code() == grpc::StatusCode::NOT_FOUND; },
      seconds(6)));
  const double evicted_after = SecondsSince(detached);
  std::printf("killed client: session resumable at frame %lld, evicted %.2f s after detach\n",
              static_cast<long long>(next), evicted_after);
  EXPECT_GE(evicted_after, 1.0);
  EXPECT_EQ(Stats(stub.get()).sessions_evicted(), 1);
  EXPECT_THAT(server.process().Stderr(), HasSubstr(absl::StrCat("session ", id, " evict")));
}

// Clients that attach and never read: the server stops generating for them (its outbox is
// bounded, and gRPC's flow control bounds what is in flight), its memory stays flat, and after
// --stall_timeout the streams end with DEADLINE_EXCEEDED; the sessions stay resumable.
TEST(StalledReaderTest, MemoryStaysBoundedAndTheStreamEndsWithAClearStatus) {
  TempDir dir;
  WriteTestModel(dir.path() / "models");
  ServerProcess server(dir.path() / "models", dir.path(), {"--stall_timeout=2s"});
  ASSERT_NE(server.port(), 0) << server.process().Stderr();
  auto stub = Connect(server.port());
  const long rss_before = server.process().RssKb();
  constexpr int kStreams = 20;
  StalledReaders readers;
  ASSERT_TRUE(OpenStalledReaders(server, stub.get(), kStreams, &readers));
  const std::vector<std::string>& ids = readers.ids;
  std::vector<std::unique_ptr<Stream>>& streams = readers.streams;
  const auto attached = Clock::now();
  auto generated = [&] {
    std::vector<int64_t> next;
    for (const std::string& id : ids) {
      v1::SessionInfo info;
      EXPECT_TRUE(GetSession(stub.get(), id, &info).ok());
      next.push_back(info.next_frame());
    }
    return next;
  };
  // Generation runs until what is in flight fills the connection's window, then stops.
  std::vector<int64_t> early = generated(), late;
  for (int i = 0; i < 40; ++i) {
    std::this_thread::sleep_for(milliseconds(100));
    late = generated();
    if (late == early) break;
    early = late;
  }
  const long rss_early = server.process().RssKb();
  std::this_thread::sleep_for(milliseconds(500));
  late = generated();
  const long rss_late = server.process().RssKb();
  EXPECT_EQ(early, late) << "generation went on for clients that read nothing";
  EXPECT_GT(*std::min_element(late.begin(), late.end()), 0);
  EXPECT_LT(rss_late - rss_early, 2048) << "KiB";
  EXPECT_LT(rss_late - rss_before, 64 * 1024) << "KiB";
  std::printf(
      "%d stalled streams: %lld..%lld frames generated each, then none; server RSS %ld -> "
      "%ld -> %ld KiB\n",
      kStreams, static_cast<long long>(*std::min_element(late.begin(), late.end())),
      static_cast<long long>(*std::max_element(late.begin(), late.end())), rss_before, rss_early,
      rss_late);

  // The server ends them (reading before that would un-stall them).
  ASSERT_TRUE(WaitFor([&] { return Stats(stub.get()).attached_sessions() == 0; }, seconds(8)));
  const double ended_after = SecondsSince(attached);
  EXPECT_GE(ended_after, 1.9);
  std::string stall_message;
  for (auto& stream : streams) {
    const grpc::Status s = Drain(stream.get());
    stall_message = s.error_message();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr("stalled"));
  }
  std::printf("stalled streams ended %.2f s after attach: %s\n", ended_after,
              stall_message.c_str());
  EXPECT_THAT(server.process().Stderr(), HasSubstr("stall"));

  // Still resumable: attach again from the next frame and read on.
  v1::SessionInfo info;
  ASSERT_TRUE(GetSession(stub.get(), ids[0], &info).ok());
  EXPECT_FALSE(info.attached());
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  auto stream = stub->StreamMotion(&ctx);
  v1::Attached again;
  ASSERT_TRUE(Attach(stream.get(), ids[0], v1::PACING_AS_FAST_AS_READ, info.next_frame(), &again));
  const std::vector<v1::Frame> frames = ReadFrames(stream.get(), 20);
  ASSERT_GE(frames.size(), 20u);
  for (size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i].index(), info.next_frame() + static_cast<int64_t>(i));
  }
  ctx.TryCancel();
  Drain(stream.get());
}

// SIGTERM while 100 clients stream (the client library, four connections): each stream gets a
// final UNAVAILABLE "server shutting down", the process exits 0 within --shutdown_deadline.
TEST(SigtermTest, HundredOpenStreamsAllGetAFinalStatusAndTheServerExitsInTime) {
  TempDir dir;
  WriteTestModel(dir.path() / "models");
  ServerProcess server(dir.path() / "models", dir.path(), {"--shutdown_deadline=3s"});
  ASSERT_NE(server.port(), 0) << server.process().Stderr();
  constexpr int kStreams = 100, kClients = 4;
  std::vector<std::unique_ptr<MotionClient>> clients;
  for (int i = 0; i < kClients; ++i) {
    ClientOptions options;
    options.target = server.address();
    options.max_reconnect_attempts = 0;  // report the server's status instead of retrying
    auto client = MotionClient::Connect(options);
    ASSERT_TRUE(client.ok()) << client.status();
    clients.push_back(*std::move(client));
  }
  std::vector<std::string> ids;
  std::vector<std::unique_ptr<std::atomic<int>>> frames;
  std::vector<std::unique_ptr<MotionStream>> streams;
  for (int i = 0; i < kStreams; ++i) {
    v1::CreateSessionRequest request;
    request.set_model("default");
    auto created = clients[i % kClients]->CreateSession(request);
    ASSERT_TRUE(created.ok()) << created.status();
    ids.push_back(created->session_id());
    frames.push_back(std::make_unique<std::atomic<int>>(0));
    StreamOptions options;
    options.pacing = v1::PACING_REALTIME;
    options.on_frame = [counter = frames.back().get()](const ReceivedFrame&) { ++*counter; };
    auto stream = clients[i % kClients]->Stream(ids.back(), options);
    ASSERT_TRUE(stream.ok()) << stream.status();
    streams.push_back(*std::move(stream));
  }
  const bool all_streaming = WaitFor(
      [&] {
        for (const auto& f : frames) {
          if (*f < 5) return false;
        }
        return true;
      },
      seconds(20));
  EXPECT_TRUE(all_streaming);
  const auto t0 = Clock::now();
  server.process().Signal(SIGTERM);
  const int code = server.process().Wait(seconds(10));
  const double exit_seconds = SecondsSince(t0);
  EXPECT_EQ(code, 0) << server.process().Stderr();
  EXPECT_LT(exit_seconds, 3.0 + 1.0);
  const std::string log = server.process().Stderr();
  std::map<std::string, int> outcomes;
  for (int i = 0; i < kStreams; ++i) {
    ASSERT_TRUE(streams[i]->WaitDone(absl::Seconds(5))) << i;
    const absl::Status s = streams[i]->Finish();
    std::string events;  // the server's log lines of this session, for a failure message
    for (size_t at = log.find(ids[i]); at != std::string::npos; at = log.find(ids[i], at + 1)) {
      events += log.substr(at, log.find('\n', at) - at) + "\n";
    }
    EXPECT_GE(*frames[i], 5) << i << "\n" << events;
    EXPECT_EQ(s.code(), absl::StatusCode::kUnavailable) << i << " " << s;
    EXPECT_THAT(std::string(s.message()), HasSubstr("server shutting down")) << i;
    ++outcomes[s.ToString()];
  }
  EXPECT_EQ(outcomes.size(), 1u);
  EXPECT_THAT(log, HasSubstr("stopped"));
  std::printf("SIGTERM with %d open streams: exit %d after %.3f s; %s\n", kStreams, code,
              exit_seconds, outcomes.begin()->first.c_str());
}

// SIGTERM while clients read nothing: their writes are blocked behind flow control, so no status
// can reach them; gRPC cancels their calls at --shutdown_deadline and the server still exits 0
// within it. Their streams end with UNAVAILABLE (the connection closing), not a hang.
TEST(SigtermTest, StalledStreamsEndWithinTheShutdownDeadline) {
  TempDir dir;
  WriteTestModel(dir.path() / "models");
  ServerProcess server(dir.path() / "models", dir.path(), {"--shutdown_deadline=2s"});
  ASSERT_NE(server.port(), 0) << server.process().Stderr();
  auto stub = Connect(server.port());
  constexpr int kStreams = 10;
  StalledReaders readers;
  ASSERT_TRUE(OpenStalledReaders(server, stub.get(), kStreams, &readers));
  const std::vector<std::string>& ids = readers.ids;
  std::vector<std::unique_ptr<Stream>>& streams = readers.streams;
  // Wait until generation has stopped: every write is held back.
  std::vector<int64_t> before(kStreams, -1);
  ASSERT_TRUE(WaitFor(
      [&] {
        std::vector<int64_t> now;
        for (const std::string& id : ids) {
          v1::SessionInfo info;
          if (!GetSession(stub.get(), id, &info).ok()) return false;
          now.push_back(info.next_frame());
        }
        const bool still = now == before && now[0] > 0;
        before = now;
        if (!still) std::this_thread::sleep_for(milliseconds(200));
        return still;
      },
      seconds(10)));
  const auto t0 = Clock::now();
  server.process().Signal(SIGTERM);
  const int code = server.process().Wait(seconds(10));
  const double exit_seconds = SecondsSince(t0);
  EXPECT_EQ(code, 0) << server.process().Stderr();
  EXPECT_LT(exit_seconds, 2.0 + 1.0) << server.process().Stderr();
  for (auto& stream : streams) {
    const grpc::Status s = Drain(stream.get());
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
  }
  std::printf("SIGTERM with %d stalled streams: exit %d after %.3f s\n", kStreams, code,
              exit_seconds);
}

// The names ListModels gives, in its order.
std::vector<std::string> ModelNames(Stub* stub) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::ListModelsResponse list;
  EXPECT_TRUE(stub->ListModels(&ctx, {}, &list).ok());
  std::vector<std::string> names;
  for (const auto& m : list.models()) names.push_back(m.name());
  return names;
}

// A corrupt and a truncated model among good ones: the good ones are served, the bad ones named
// in the log, and the server runs.
TEST(BadModelFilesTest, GoodModelsAreServedAndBadOnesReported) {
  TempDir dir;
  const fs::path models = dir.path() / "models";
  WriteTestModel(models, "default");
  WriteTestModel(models, "second");
  const std::string good = *util::ReadFile((models / "default.tdbn").string());
  std::string corrupt = good;
  for (size_t i = corrupt.size() / 2; i < corrupt.size() / 2 + 16; ++i) corrupt[i] ^= 0x5a;
  ASSERT_TRUE(util::WriteFileAtomically((models / "corrupt.tdbn").string(), corrupt).ok());
  ASSERT_TRUE(util::WriteFileAtomically((models / "truncated.tdbn").string(),
                                        good.substr(0, good.size() / 3))
                  .ok());
  ASSERT_TRUE(util::WriteFileAtomically((models / "empty.tdbn").string(), "").ok());
  ServerProcess server(models, dir.path());
  ASSERT_NE(server.port(), 0) << server.process().Stderr();
  auto stub = Connect(server.port());
  EXPECT_EQ(ModelNames(stub.get()), (std::vector<std::string>{"default", "second"}));
  const std::string log = server.process().Stderr();
  for (const char* bad : {"corrupt.tdbn", "truncated.tdbn", "empty.tdbn"}) {
    EXPECT_THAT(log, HasSubstr(absl::StrCat("skipped model ", (models / bad).string(), ": ")))
        << log;
  }
  std::string id;
  EXPECT_EQ(TryCreateSession(stub.get(), &id, "corrupt").error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_TRUE(TryCreateSession(stub.get(), &id, "second").ok());
  EXPECT_TRUE(server.process().running());
  std::printf("%s", log.c_str());
}

// SIGHUP reads the models directory again while a stream is open: a model copied in is served, a
// removed one refuses new sessions, a half-written one is reported and changes nothing, and the
// open stream goes on without a gap.
TEST(ReloadTest, SighupServesTheModelsDirectoryAsItIsNowWhileAStreamGoesOn) {
  TempDir dir;
  const fs::path models = dir.path() / "models";
  WriteTestModel(models, "default");
  WriteTestModel(models, "old");
  ServerProcess server(models, dir.path());
  ASSERT_NE(server.port(), 0) << server.process().Stderr();
  auto stub = Connect(server.port());
  const std::string id = CreateSession(stub.get());
  grpc::ClientContext stream_ctx;
  SetDeadline(&stream_ctx, std::chrono::seconds(60));
  auto stream = stub->StreamMotion(&stream_ctx);
  ASSERT_TRUE(Attach(stream.get(), id, v1::PACING_REALTIME));
  std::vector<v1::Frame> frames = ReadFrames(stream.get(), 20);

  WriteTestModel(models, "new");
  fs::remove(models / "old.tdbn");
  const std::string good = *util::ReadFile((models / "default.tdbn").string());
  ASSERT_TRUE(
      util::WriteFileAtomically((models / "partial.tdbn").string(), good.substr(0, good.size() / 2))
          .ok());
  server.process().Signal(SIGHUP);
  ASSERT_TRUE(WaitFor(
      [&] {
        return server.process().Stderr().find("SIGHUP: models reloaded") != std::string::npos;
      },
      std::chrono::seconds(20)))
      << server.process().Stderr();
  const std::string log = server.process().Stderr();
  EXPECT_THAT(log, HasSubstr("loaded model new"));
  EXPECT_THAT(log, HasSubstr("removed model old"));
  EXPECT_THAT(log, HasSubstr(absl::StrCat("skipped model ", (models / "partial.tdbn").string())));
  EXPECT_THAT(log, HasSubstr("2 served, 1 added, 0 replaced, 1 removed, 1 skipped")) << log;
  EXPECT_EQ(ModelNames(stub.get()), (std::vector<std::string>{"default", "new"}));
  std::string other;
  EXPECT_TRUE(TryCreateSession(stub.get(), &other, "new").ok());
  EXPECT_EQ(TryCreateSession(stub.get(), &other, "old").error_code(), grpc::StatusCode::NOT_FOUND);

  const std::vector<v1::Frame> more = ReadFrames(stream.get(), 20);
  ASSERT_EQ(more.size(), 20u);
  EXPECT_EQ(more.front().index(), frames.back().index() + 1);
  EXPECT_TRUE(server.process().running());
  stream_ctx.TryCancel();
  Drain(stream.get());
}

std::string TinyRecipe() {
  const std::string data = fs::absolute("data/cmu").string();
  return absl::StrCat("name: \"tiny\"\n", "clips { skeleton: \"", data, "/35.asf\" motion: \"",
                      data, "/35_01.amc\" label: \"walk\" }\n", "clips { skeleton: \"", data,
                      "/35.asf\" motion: \"", data, "/35_17.amc\" label: \"run\" }\n",
                      "layers { part_hidden: 8 order: 3 }\n", "control { gait_units: 4 }\n",
                      "part_rbm { epochs: 40 batch_size: 50 }\n",
                      "crbm { epochs: 40 batch_size: 50 }\n", "seed: 5\n");
}

std::set<std::string> Listing(const fs::path& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.insert(e.path().filename().string());
  return out;
}

// tdbn-train with a file-size limit far below the model's size (the disk is "full" mid-write):
// a clear error, no partial file, and the model that was there before is untouched.
TEST(FullDiskTest, TrainingOntoAFullDiskLeavesThePreviousModelUntouched) {
  TempDir dir;
  const fs::path out_dir = dir.path() / "out";
  fs::create_directories(out_dir);
  const fs::path recipe = dir.path() / "tiny.recipe";
  ASSERT_TRUE(util::WriteFileAtomically(recipe.string(), TinyRecipe()).ok());
  const fs::path out = out_dir / "tiny.tdbn";
  const std::string previous = "the previous model\n";
  ASSERT_TRUE(util::WriteFileAtomically(out.string(), previous).ok());
  const std::vector<std::string> argv = {BinaryDir() + "/tools/train/tdbn-train",
                                         "--recipe",
                                         recipe.string(),
                                         "--out",
                                         out.string(),
                                         "--epochs-scale",
                                         "0.1",
                                         "--quiet"};
  SubprocessOptions limited;
  limited.in_child = [] {
    signal(SIGXFSZ, SIG_IGN);  // writes past the limit fail with EFBIG instead of killing
    rlimit limit = {4096, 4096};
    setrlimit(RLIMIT_FSIZE, &limit);
  };
  Subprocess full(argv, dir.path(), limited);
  ASSERT_EQ(full.Wait(seconds(60)), 1) << full.Stderr();
  const std::string err = full.Stderr();
  EXPECT_THAT(err, HasSubstr(out.string()));
  EXPECT_THAT(err, HasSubstr("File too large"));
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_EQ(*util::ReadFile(out.string()), previous);
  EXPECT_EQ(Listing(out_dir), (std::set<std::string>{"tiny.tdbn"})) << "a temporary was left";
  std::printf("full disk: %s", err.c_str());

  // The same run with room succeeds: the limit was the only problem.
  Subprocess roomy(argv, dir.path());
  ASSERT_EQ(roomy.Wait(seconds(60)), 0) << roomy.Stderr();
  EXPECT_TRUE(io::ReadModelFile(out.string()).ok());
  EXPECT_EQ(Listing(out_dir), (std::set<std::string>{"tiny.tdbn"}));
}

// Unwritable destinations: the writer's error names the path and nothing is created.
TEST(FullDiskTest, UnwritableDestinationsAreClearErrors) {
  TempDir dir;
  const fs::path file = dir.path() / "a_file";
  ASSERT_TRUE(util::WriteFileAtomically(file.string(), "x").ok());
  for (const fs::path& path : {file / "model.tdbn", dir.path() / "no_such_dir" / "model.tdbn",
                               fs::path("/proc/tdbn_fault_test.tdbn")}) {
    const absl::Status s = io::WriteModelFile(*WalkRunModel(), path.string());
    EXPECT_FALSE(s.ok()) << path;
    EXPECT_THAT(std::string(s.message()), HasSubstr(path.parent_path().string())) << s;
    EXPECT_FALSE(fs::exists(path));
  }
  EXPECT_EQ(Listing(dir.path()), (std::set<std::string>{"a_file"}));
}

}  // namespace
}  // namespace tdbn::testing
