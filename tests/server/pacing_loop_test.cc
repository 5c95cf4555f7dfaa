// The pacing loop's schedule without gRPC, with time driven by the test: the lookahead batch, the
// due-time heap (RunOnce's answer), and sessions woken through SessionWakeups rather than found
// by a scan.
#include "server/pacing_loop.h"

#include <chrono>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "core/io/model_file.h"
#include "gtest/gtest.h"
#include "server/model_repository.h"
#include "server/session_registry.h"
#include "tests/common/test_model.h"

namespace tdbn::server {
namespace {

constexpr int64_t kSec = 1000000000;
constexpr int64_t kMs = 1000000;
constexpr int64_t kFrame = kSec / 40;  // the test model's frame period

class CountingSink : public StreamSink {
 public:
  void OnFramesReady() override { ++ready; }
  void OnSessionEnded(const absl::Status& s) override { ended = s; }
  int ready = 0;
  absl::Status ended;
};

class PacingLoopTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(models_.Add("walkrun", testing::WalkRunModel()).ok());
    UseShards(1);
  }

  // A fresh registry whose sessions are paced by `shards` loops.
  void UseShards(int shards) {
    RegistryOptions ro;
    ro.max_sessions = 8;
    ro.idle_ttl_ns = 1000 * kSec;  // eviction out of the way
    ro.limits.max_frames_per_chunk = 4;
    ro.pacing_shards = shards;
    registry_ = std::make_unique<SessionRegistry>(&models_, ro, nullptr);
  }

  // Loop options for these tests: the scan fallback off, so only the heap and wakeups count.
  static PacingOptions NoRescan(int64_t lookahead_ns, int shard = 0) {
    PacingOptions o;
    o.shard = shard;
    o.lookahead_ns = lookahead_ns;
    o.rescan_period_ns = 1000 * kSec;
    return o;
  }

  std::shared_ptr<Session> Attached(const std::shared_ptr<StreamSink>& sink, int64_t at_ns,
                                    v1::Pacing pacing = v1::PACING_REALTIME) {
    v1::CreateSessionRequest req;
    req.set_model("walkrun");
    req.set_seed(9);
    auto s = registry_->Create(req, at_ns);
    EXPECT_TRUE(s.ok()) << s.status();
    if (!s.ok()) return nullptr;
    Session::AttachOptions opts;
    opts.pacing = pacing;
    EXPECT_TRUE((*s)->Attach(sink, opts, at_ns).ok());
    return *s;
  }

  std::vector<int64_t> Take(Session& s, const StreamSink* sink) {
    std::vector<int64_t> out;
    for (const auto& f : s.TakeFrames(sink, 1000)) out.push_back(f->index);
    return out;
  }

  ModelRepository models_;
  std::unique_ptr<SessionRegistry> registry_;
  const int64_t t0_ = 500 * kSec;
};

TEST_F(PacingLoopTest, LookaheadStepsFramesDueWithinItAndNoEarlier) {
  PacingLoop loop(registry_.get(), NoRescan(1 * kMs));
  auto sink = std::make_shared<CountingSink>();
  auto s = Attached(sink, t0_);
  loop.RunOnce(t0_);  // frame 0 is due at the attach
  EXPECT_EQ(Take(*s, sink.get()), std::vector<int64_t>({0}));
  // Frame 1 is due at t0 + 25 ms: not yet 1.1 ms before, yes 1 ms before (at most 1 ms early).
  loop.RunOnce(t0_ + kFrame - 1100000);
  EXPECT_TRUE(Take(*s, sink.get()).empty());
  loop.RunOnce(t0_ + kFrame - 1 * kMs);
  auto frames = s->TakeFrames(sink.get(), 10);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0]->index, 1);
  EXPECT_EQ(DecodeFrame(*frames[0]).timestamp_ns(),
            kFrame);  // stamped with its schedule, not its making
  v1::Pacing pacing;
  EXPECT_EQ(s->stream_counters(&pacing)->late_frames, 0);
}

// With a lead D (and lookahead L) the loop asks to be woken D before a frame is due and makes it
// then: D to D + L early, stamped with its schedule, never counted late.
TEST_F(PacingLoopTest, LeadMakesFramesThatLongBeforeTheyAreDue) {
  PacingOptions options = NoRescan(1 * kMs);
  options.lead_ns = 3 * kMs;
  PacingLoop loop(registry_.get(), options);
  auto sink = std::make_shared<CountingSink>();
  auto s = Attached(sink, t0_);
  EXPECT_EQ(loop.RunOnce(t0_), t0_ + kFrame - 3 * kMs);  // frame 1 is due at t0 + 25 ms
  EXPECT_EQ(Take(*s, sink.get()), std::vector<int64_t>({0}));
  loop.RunOnce(t0_ + kFrame - 4 * kMs - 100000);  // 4.1 ms early: beyond D + L
  EXPECT_TRUE(Take(*s, sink.get()).empty());
  EXPECT_EQ(loop.RunOnce(t0_ + kFrame - 4 * kMs), t0_ + 2 * kFrame - 3 * kMs);
  auto frames = s->TakeFrames(sink.get(), 10);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0]->index, 1);
  EXPECT_EQ(DecodeFrame(*frames[0]).timestamp_ns(), kFrame);
  // A control set now, 21 ms before frame 2 is due, applies from frame 2; one set after the loop
  // has made frame 2 (3 ms early) applies from frame 3.
  v1::Control run;
  run.set_named("run");
  EXPECT_EQ(*s->SetControl(run, "set_control", t0_ + kFrame - 4 * kMs), 2);
  loop.RunOnce(t0_ + 2 * kFrame - 3 * kMs);
  EXPECT_EQ(*s->SetControl(run, "set_control", t0_ + 2 * kFrame - 2 * kMs), 3);
  v1::Pacing pacing;
  EXPECT_EQ(s->stream_counters(&pacing)->late_frames, 0);
}

TEST_F(PacingLoopTest, RunOnceAnswersTheEarliestDueTimeAndBatchesWhatFallsInTheLookahead) {
  PacingLoop loop(registry_.get(), NoRescan(1 * kMs));
  auto sink_a = std::make_shared<CountingSink>();
  auto sink_b = std::make_shared<CountingSink>();
  auto sink_c = std::make_shared<CountingSink>();
  auto a = Attached(sink_a, t0_);
  auto b = Attached(sink_b, t0_ + kMs / 2);
  auto c = Attached(sink_c, t0_ + 5 * kMs);
  // Frame 0 of all three is due by t0 + 5 ms.
  EXPECT_EQ(loop.RunOnce(t0_ + 5 * kMs), t0_ + kFrame);  // a's frame 1 is the earliest due
  EXPECT_EQ(Take(*a, sink_a.get()).size(), 1u);
  EXPECT_EQ(Take(*b, sink_b.get()).size(), 1u);
  EXPECT_EQ(Take(*c, sink_c.get()).size(), 1u);
  // Woken when a's frame 1 is due: b's (0.5 ms later) comes in the same batch, c's does not.
  EXPECT_EQ(loop.RunOnce(t0_ + kFrame), t0_ + 5 * kMs + kFrame);
  EXPECT_EQ(Take(*a, sink_a.get()), std::vector<int64_t>({1}));
  EXPECT_EQ(Take(*b, sink_b.get()), std::vector<int64_t>({1}));
  EXPECT_TRUE(Take(*c, sink_c.get()).empty());
  EXPECT_EQ(sink_a->ready, 2);
  EXPECT_EQ(sink_c->ready, 1);
}

TEST_F(PacingLoopTest, SessionsWakeTheLoopThemselvesWithoutAScan) {
  PacingLoop loop(registry_.get(), NoRescan(0));
  loop.RunOnce(t0_);  // the first run's scan: nothing attached yet
  // Attached after that scan: only its wakeup can bring it to the loop.
  auto sink = std::make_shared<CountingSink>();
  auto s = Attached(sink, t0_ + kSec, v1::PACING_AS_FAST_AS_READ);
  loop.RunOnce(t0_ + kSec);
  // AS_FAST_AS_READ buffers two chunks (4 frames each here), then the session is parked.
  std::vector<int64_t> got = Take(*s, sink.get());
  ASSERT_EQ(got.size(), 8u);
  // Parked, it is in no heap: the reader taking frames is what woke it for two more chunks, and
  // without another take nothing more is made.
  loop.RunOnce(t0_ + kSec);
  loop.RunOnce(t0_ + kSec);
  for (int64_t i : Take(*s, sink.get())) got.push_back(i);
  ASSERT_EQ(got.size(), 16u);
  for (size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], static_cast<int64_t>(i));

  // Pause parks it too; Resume wakes it.
  s->Pause(t0_ + 2 * kSec);
  loop.RunOnce(t0_ + 2 * kSec);
  Take(*s, sink.get());
  loop.RunOnce(t0_ + 2 * kSec);
  EXPECT_TRUE(Take(*s, sink.get()).empty());
  s->Resume(t0_ + 3 * kSec);
  loop.RunOnce(t0_ + 3 * kSec);
  EXPECT_EQ(Take(*s, sink.get()).size(), 8u);
}

TEST_F(PacingLoopTest, AStaleHeapEntryDoesNotDelayAReattachedStream) {
  PacingLoop loop(registry_.get(), NoRescan(0));
  auto sink = std::make_shared<CountingSink>();
  auto s = Attached(sink, t0_);
  loop.RunOnce(t0_);  // frame 0; frame 1 goes into the heap for t0 + 25 ms
  s->Detach(sink.get(), t0_ + 10 * kMs);
  // Re-attached 10 ms later: its schedule restarts, frame 1 is due now, not at t0 + 25 ms.
  auto sink2 = std::make_shared<CountingSink>();
  ASSERT_TRUE(s->Attach(sink2, {}, t0_ + 10 * kMs).ok());
  loop.RunOnce(t0_ + 10 * kMs);
  std::vector<int64_t> got = Take(*s, sink2.get());
  ASSERT_FALSE(got.empty());
  EXPECT_EQ(got.back(), 1);
  // The old entry (t0 + 25 ms) is stale: nothing is stepped then; the next is at t0 + 35 ms.
  EXPECT_EQ(loop.RunOnce(t0_ + kFrame), t0_ + 10 * kMs + kFrame);
  EXPECT_TRUE(Take(*s, sink2.get()).empty());
}

// Two step threads and chunks of one session, so every wake is cut and shared: each session
// still gets each frame once, in order, with the same motion as when one thread steps it, and each
// stream is told once per wake.
TEST_F(PacingLoopTest, StepThreadsShareAWakeAndChangeNothingButWhoSteps) {
  PacingOptions threaded = NoRescan(0);
  threaded.step_threads = 2;
  threaded.sessions_per_chunk = 1;
  threaded.streams_per_chunk = 1;
  PacingLoop parallel(registry_.get(), threaded);
  constexpr int kSessions = 4;  // and a fifth below, a single-threaded twin (the registry holds 8)
  std::vector<std::shared_ptr<CountingSink>> sinks;
  std::vector<std::shared_ptr<Session>> sessions;
  for (int i = 0; i < kSessions; ++i) {
    sinks.push_back(std::make_shared<CountingSink>());
    sessions.push_back(Attached(sinks.back(), t0_, v1::PACING_AS_FAST_AS_READ));
  }
  std::vector<std::vector<std::string>> wires(kSessions);
  for (int wake = 0; wake < 20; ++wake) {
    parallel.RunOnce(t0_ + wake * kMs);
    for (int i = 0; i < kSessions; ++i) {
      for (const auto& f : sessions[i]->TakeFrames(sinks[i].get(), 1000)) {
        ASSERT_EQ(f->index, static_cast<int64_t>(wires[i].size())) << "session " << i;
        wires[i].push_back(f->wire);
      }
    }
  }
  for (int i = 0; i < kSessions; ++i) {
    EXPECT_GE(wires[i].size(), 40u) << i;  // 2 chunks of 4 per wake it was not parked
    EXPECT_LE(sinks[i]->ready, 20) << i;   // told at most once per wake
  }

  // The same seed stepped by one thread, one session at a time: the same frames (the wall-clock
  // stamp aside, which the comparison leaves out).
  PacingLoop serial(registry_.get(), NoRescan(0));
  auto sink = std::make_shared<CountingSink>();
  auto twin = Attached(sink, t0_, v1::PACING_AS_FAST_AS_READ);
  std::vector<v1::Frame> got;
  while (got.size() < wires[0].size()) {
    serial.RunOnce(t0_);
    for (const auto& f : twin->TakeFrames(sink.get(), 1000)) got.push_back(DecodeFrame(*f));
  }
  for (size_t k = 0; k < wires[0].size(); ++k) {
    v1::Frame want;
    ASSERT_TRUE(want.ParseFromString(wires[0][k]));
    want.clear_server_time_unix_ns();
    got[k].clear_server_time_unix_ns();
    ASSERT_EQ(got[k].SerializeAsString(), want.SerializeAsString()) << "frame " << k;
  }
}

TEST_F(PacingLoopTest, RealtimeStaysOnLoopZeroAndAsFastStreamsAreDealtToTheOthers) {
  UseShards(3);
  EXPECT_EQ(registry_->ShardFor(v1::PACING_REALTIME), 0);
  EXPECT_EQ(registry_->ShardFor(v1::PACING_UNSPECIFIED), 0);
  EXPECT_EQ(registry_->ShardFor(v1::PACING_AS_FAST_AS_READ), 1);
  EXPECT_EQ(registry_->ShardFor(v1::PACING_AS_FAST_AS_READ), 2);
  EXPECT_EQ(registry_->ShardFor(v1::PACING_REALTIME), 0);
  EXPECT_EQ(registry_->ShardFor(v1::PACING_AS_FAST_AS_READ), 1);
  UseShards(1);  // no loop of their own: loop 0 paces everything
  EXPECT_EQ(registry_->ShardFor(v1::PACING_AS_FAST_AS_READ), 0);
}

// A session re-attached to another loop is stepped by that loop only, from the frame after the
// last one the first loop made: no gap, no repeat, no frame made twice; the first loop's schedule
// entry for it is dropped, and its Reschedule changes nothing.
TEST_F(PacingLoopTest, AStreamMovedToAnotherLoopIsSteppedThereOnly) {
  UseShards(2);
  PacingLoop realtime(registry_.get(), NoRescan(0, /*shard=*/0));
  PacingLoop fast(registry_.get(), NoRescan(0, /*shard=*/1));
  auto sink = std::make_shared<CountingSink>();
  auto s = Attached(sink, t0_);
  ASSERT_EQ(s->shard(), 0);
  realtime.RunOnce(t0_);  // frame 0; frame 1 scheduled on loop 0 for t0 + 25 ms
  EXPECT_EQ(fast.RunOnce(t0_), std::numeric_limits<int64_t>::max());
  EXPECT_EQ(Take(*s, sink.get()), std::vector<int64_t>({0}));
  s->Detach(sink.get(), t0_ + 10 * kMs);

  auto sink2 = std::make_shared<CountingSink>();
  Session::AttachOptions opts;
  opts.pacing = v1::PACING_AS_FAST_AS_READ;
  opts.shard = 1;
  ASSERT_TRUE(s->Attach(sink2, opts, t0_ + 10 * kMs).ok());
  EXPECT_EQ(s->shard(), 1);
  // Loop 0's entry comes due and is dropped; only loop 1's wakeup brings the session to it.
  EXPECT_GT(realtime.RunOnce(t0_ + kFrame), t0_ + kFrame);
  EXPECT_TRUE(Take(*s, sink2.get()).empty());
  EXPECT_EQ(s->Reschedule(t0_ + kFrame, /*shard=*/0), std::numeric_limits<int64_t>::max());
  fast.RunOnce(t0_ + kFrame);
  std::vector<int64_t> got = Take(*s, sink2.get());  // two chunks of 4, then parked
  fast.RunOnce(t0_ + kFrame);                        // the take made room: two more
  realtime.RunOnce(t0_ + 2 * kFrame);
  for (int64_t i : Take(*s, sink2.get())) got.push_back(i);
  ASSERT_EQ(got.size(), 16u);
  for (size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], static_cast<int64_t>(i + 1));
}

// A loop that does not evict (all but loop 0) and has nothing to pace sleeps until woken: its
// answer must not be "now", or its thread would spin.
TEST_F(PacingLoopTest, AnIdleLoopThatDoesNotEvictSleepsUntilWoken) {
  UseShards(2);
  PacingLoop fast(registry_.get(), NoRescan(0, /*shard=*/1));
  EXPECT_EQ(fast.RunOnce(t0_), std::numeric_limits<int64_t>::max());
  PacingLoop realtime(registry_.get(), NoRescan(0, /*shard=*/0));
  EXPECT_LE(realtime.RunOnce(t0_), t0_ + kSec);  // loop 0 comes back to evict
}

// A reload that replaces a model leaves the old one to the sessions still on it; once the last of
// them is gone the loop drops the old model's batch (its stepper and buffers) as well: each
// reload used to add one batch per step thread for good.
TEST_F(PacingLoopTest, AReplacedModelsBatchGoesWithItsLastSession) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(::testing::TempDir()) / "pacing_replaced_model";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path file = dir / "walkrun.tdbn";
  auto write = [&](int age_s) {
    ASSERT_TRUE(io::WriteModelFile(*testing::WalkRunModel(), file.string()).ok());
    fs::last_write_time(file, fs::file_time_type::clock::now() - std::chrono::seconds(age_s));
  };
  write(100);
  ModelRepository repo;
  std::vector<std::string> errors;
  ASSERT_TRUE(repo.LoadDirectory(dir.string(), io::ReadModelFile, &errors).ok());
  RegistryOptions ro;
  ro.max_sessions = 8;
  ro.idle_ttl_ns = 1000 * kSec;
  SessionRegistry registry(&repo, ro, nullptr);
  PacingLoop loop(&registry, NoRescan(0));
  auto attach = [&](int64_t at_ns) -> std::shared_ptr<Session> {
    v1::CreateSessionRequest req;
    req.set_model("walkrun");
    auto s = registry.Create(req, at_ns);
    EXPECT_TRUE(s.ok()) << s.status();
    if (!s.ok()) return nullptr;
    EXPECT_TRUE((*s)->Attach(std::make_shared<CountingSink>(), {}, at_ns).ok());
    return *s;
  };

  std::shared_ptr<Session> on_old = attach(t0_);
  ASSERT_NE(on_old, nullptr);
  loop.RunOnce(t0_);
  EXPECT_EQ(loop.model_batches_for_testing(), 1u);
  std::weak_ptr<const model::Model> old_model = on_old->shared_model();

  write(50);
  absl::StatusOr<ReloadReport> reload = repo.Reload();
  ASSERT_TRUE(reload.ok()) << reload.status();
  ASSERT_EQ(reload->replaced, std::vector<std::string>{"walkrun"});
  std::shared_ptr<Session> on_new = attach(t0_ + kFrame);
  ASSERT_NE(on_new, nullptr);
  ASSERT_NE(on_new->shared_model(), old_model.lock());
  loop.RunOnce(t0_ + kFrame);
  EXPECT_EQ(loop.model_batches_for_testing(), 2u) << "one batch per model stepped";

  ASSERT_TRUE(registry.Close(on_old->id()).ok());
  on_old.reset();
  EXPECT_TRUE(old_model.expired()) << "nothing but the closed session held the old model";
  loop.RunOnce(t0_ + 2 * kFrame);
  EXPECT_EQ(loop.model_batches_for_testing(), 1u);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace tdbn::server
