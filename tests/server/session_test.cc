// Session, registry and pacing-loop logic without gRPC, on a model trained from real clips, with
// time driven by the test.
#include "server/session.h"

#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "server/model_repository.h"
#include "server/pacing_loop.h"
#include "server/session_registry.h"
#include "tests/common/test_model.h"

namespace tdbn::server {
namespace {

constexpr int64_t kSec = 1000000000;

class FakeSink : public StreamSink {
 public:
  void OnFramesReady() override { ++ready; }
  void OnSessionEnded(const absl::Status& s) override { ended = s; }
  int ready = 0;
  absl::Status ended;
};

class SessionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(models_.Add("walkrun", testing::WalkRunModel()).ok());
    RegistryOptions ro;
    ro.max_sessions = 3;
    ro.idle_ttl_ns = 10 * kSec;
    ro.limits.retained_frames = 50;
    ro.limits.resume_window_frames = 64 * 50;  // a checkpoint every 50 frames
    ro.limits.max_frames_per_chunk = 8;
    registry_ = std::make_unique<SessionRegistry>(
        &models_, ro, [this](const std::string& l) { log_.push_back(l); });
    loop_ = std::make_unique<PacingLoop>(registry_.get());
  }

  std::shared_ptr<Session> NewSession(uint64_t seed = 5) {
    v1::CreateSessionRequest req;
    req.set_model("walkrun");
    req.set_seed(seed);
    auto s = registry_->Create(req, now_);
    EXPECT_TRUE(s.ok()) << s.status();
    return s.ok() ? *s : nullptr;
  }

  static Session::AttachOptions Fast() {
    Session::AttachOptions fast;
    fast.pacing = v1::PACING_AS_FAST_AS_READ;
    return fast;
  }
  // A new session with an AS_FAST_AS_READ stream to `sink` attached (null on failure).
  std::shared_ptr<Session> NewFastSession(const std::shared_ptr<FakeSink>& sink) {
    auto s = NewSession();
    if (s == nullptr || !s->Attach(sink, Fast(), now_).ok()) return nullptr;
    return s;
  }

  // Drains everything the sink has, returns frame indices.
  std::vector<int64_t> Drain(Session& s, FakeSink* sink,
                             std::vector<SharedFrame>* frames = nullptr) {
    std::vector<int64_t> out;
    for (const auto& f : s.TakeFrames(sink, 1000)) {
      out.push_back(f->index);
      if (frames) frames->push_back(f);
    }
    return out;
  }

  ModelRepository models_;
  std::unique_ptr<SessionRegistry> registry_;
  std::unique_ptr<PacingLoop> loop_;
  std::vector<std::string> log_;
  int64_t now_ = 1000 * kSec;
};

TEST_F(SessionTest, RealtimeScheduleIsStartPlusNOverFpsWithoutDrift) {
  auto s = NewSession();
  auto sink = std::make_shared<FakeSink>();
  Session::AttachOptions opts;
  opts.pacing = v1::PACING_REALTIME;
  ASSERT_TRUE(s->Attach(sink, opts, now_).ok());
  const double fps = s->model().fps;
  ASSERT_EQ(fps, 40.0);
  std::vector<int64_t> got;
  // Tick at irregular times over 60 s; frames due by t must be exactly floor(t*fps)+1.
  int64_t t = now_;
  for (int i = 0; i < 400; ++i) {
    t += (i % 7 + 1) * 21000000;  // 21..147 ms steps
    loop_->RunOnce(t);
    for (int64_t idx : Drain(*s, sink.get())) got.push_back(idx);
    const int64_t expected = (t - now_) * 40 / kSec + 1;
    ASSERT_EQ(static_cast<int64_t>(got.size()), expected) << "at tick " << i;
  }
  for (size_t i = 0; i < got.size(); ++i) ASSERT_EQ(got[i], static_cast<int64_t>(i));
  EXPECT_GT(sink->ready, 0);
}

TEST_F(SessionTest, SlowReaderBoundsOutboxAndReportsLag) {
  auto s = NewSession();
  auto sink = std::make_shared<FakeSink>();
  ASSERT_TRUE(s->Attach(sink, {}, now_).ok());
  loop_->RunOnce(now_ + 10 * kSec);  // 401 frames due, nobody reads
  int64_t next_due;
  EXPECT_EQ(s->FramesWanted(now_ + 10 * kSec, &next_due), 0);
  std::vector<int64_t> first = Drain(*s, sink.get());
  EXPECT_EQ(first.size(), 8u);  // SessionLimits::realtime_outbox
  loop_->RunOnce(now_ + 10 * kSec + 1);
  std::vector<int64_t> second = Drain(*s, sink.get());
  ASSERT_FALSE(second.empty());
  EXPECT_EQ(second.front(), first.back() + 1);  // contiguous: no frame skipped
  v1::Pacing pacing;
  auto counters = s->stream_counters(&pacing);
  ASSERT_TRUE(counters.has_value());
  EXPECT_GT(counters->lag_ms, 9000);
  EXPECT_GT(counters->late_frames, 0);
}

TEST_F(SessionTest, AsFastAsReadIsFlowControlled) {
  auto s = NewSession();
  auto sink = std::make_shared<FakeSink>();
  Session::AttachOptions opts;
  opts.pacing = v1::PACING_AS_FAST_AS_READ;
  opts.max_frames_per_chunk = 100;  // capped by the server's 8
  auto a = s->Attach(sink, opts, now_);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->max_frames_per_chunk, 8);
  loop_->RunOnce(now_);
  int64_t next_due;
  EXPECT_EQ(s->FramesWanted(now_, &next_due), 0);  // 2 chunks buffered, then waits for the reader
  EXPECT_EQ(s->TakeFrames(sink.get(), 8).size(), 8u);
  EXPECT_EQ(s->FramesWanted(now_, &next_due), 8);
}

TEST_F(SessionTest, ResumeFromRetainedFrameHasNoGapOrRepeat) {
  auto s = NewSession();
  auto sink = std::make_shared<FakeSink>();
  ASSERT_TRUE(s->Attach(sink, {}, now_).ok());
  loop_->RunOnce(now_ + kSec / 4);
  std::vector<SharedFrame> before;
  std::vector<int64_t> seen = Drain(*s, sink.get(), &before);
  ASSERT_GE(seen.size(), 5u);
  // The client received only the first 3 of these before the connection broke.
  s->Detach(sink.get(), now_ + kSec / 4);
  auto sink2 = std::make_shared<FakeSink>();
  Session::AttachOptions opts;
  opts.from_frame = 3;
  auto a = s->Attach(sink2, opts, now_ + kSec);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->first_frame, 3);
  loop_->RunOnce(now_ + kSec);
  std::vector<SharedFrame> after;
  std::vector<int64_t> resumed = Drain(*s, sink2.get(), &after);
  ASSERT_GT(resumed.size(), seen.size() - 3);
  for (size_t i = 0; i < resumed.size(); ++i) EXPECT_EQ(resumed[i], static_cast<int64_t>(3 + i));
  // Re-sent frames are the same frames, not regenerated ones.
  for (size_t i = 3; i < before.size(); ++i) {
    EXPECT_EQ(after[i - 3]->wire, before[i]->wire);
    EXPECT_EQ(DecodeFrame(*after[i - 3]).joint_angles_deg(0),
              DecodeFrame(*before[i]).joint_angles_deg(0));
  }
}

// A frame as the client sees it, less the server's wall clock: what a frame made again after a
// rewind must reproduce.
std::string Content(const EncodedFrame& encoded) {
  v1::Frame f = DecodeFrame(encoded);
  f.clear_server_time_unix_ns();
  return f.SerializeAsString();
}

// Reads an AS_FAST_AS_READ stream until `count` more frames have come, checking that they are
// contiguous from `*next`.
void ReadFast(PacingLoop& loop, Session& s, FakeSink* sink, int64_t now, int count, int64_t* next,
              std::vector<SharedFrame>* frames) {
  for (int tries = 0; count > 0 && tries < 100000; ++tries) {
    loop.RunOnce(now);
    for (auto& f : s.TakeFrames(sink, count)) {
      ASSERT_EQ(f->index, *next);
      ++*next;
      --count;
      frames->push_back(std::move(f));
    }
  }
  ASSERT_EQ(count, 0) << "the stream stalled";
}

// What an AS_FAST_AS_READ stream had in flight when it broke can be far more than the retained
// frames (an HTTP/2 window and two socket buffers): the resume makes those frames again from a
// checkpoint, with the controls and perturbation they had, and goes on from there.
TEST_F(SessionTest, AsFastResumeFromBeforeTheRetainedFramesMakesThemAgainExactly) {
  auto sink = std::make_shared<FakeSink>();
  auto s = NewFastSession(sink);
  ASSERT_NE(s, nullptr);
  std::vector<SharedFrame> sent;
  int64_t next = 0;
  ReadFast(*loop_, *s, sink.get(), now_, 150, &next, &sent);
  v1::Control run;
  run.set_named("run");
  // Up to two chunks are made ahead of the reader: the change applies from the next one made.
  ASSERT_EQ(*s->SetControl(run, "set_control", now_), s->Info(now_).next_frame());
  ReadFast(*loop_, *s, sink.get(), now_, 70, &next, &sent);
  v1::Perturb perturb;
  perturb.set_part(v1::BODY_PART_LEFT_LEG);
  perturb.set_delay_frames(20);
  perturb.set_duration_frames(30);
  ASSERT_TRUE(s->Perturb(perturb, "perturb", now_).ok());
  ReadFast(*loop_, *s, sink.get(), now_, 180, &next, &sent);
  s->Detach(sink.get(), now_);
  const v1::SessionInfo before = s->Info(now_);
  const int64_t made = before.next_frame();
  EXPECT_GE(made, next);
  EXPECT_EQ(before.retained_from(), 0);  // 50 retained; checkpoints reach back to the start
  int perturbed = 0;
  for (const auto& f : sent) perturbed += DecodeFrame(*f).perturbed();
  EXPECT_EQ(perturbed, 30);

  // The client had read up to frame 122 only.
  auto sink2 = std::make_shared<FakeSink>();
  Session::AttachOptions resume = Fast();
  resume.from_frame = 123;
  auto a = s->Attach(sink2, resume, now_);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->first_frame, 123);
  EXPECT_EQ(s->Info(now_).next_frame(), made) << "frames made again are not new frames";
  // A change made while frames are made again applies from the first new one.
  v1::Control walk;
  walk.set_named("walk");
  ASSERT_EQ(*s->SetControl(walk, "set_control", now_), made);
  std::vector<SharedFrame> again;
  int64_t resumed = 123;
  ReadFast(*loop_, *s, sink2.get(), now_, static_cast<int>(made - 123) + 10, &resumed, &again);
  for (int64_t i = 123; i < next; ++i) {
    ASSERT_EQ(Content(*again[i - 123]), Content(*sent[i])) << "frame " << i;
  }
  EXPECT_EQ(DecodeFrame(*again[made - 1 - 123]).control().named(), "run");
  EXPECT_EQ(DecodeFrame(*again[made - 123]).control().named(), "walk");
}

// A rewind decided while the frame is being stepped takes effect after it; a REALTIME stream may
// resume an AS_FAST_AS_READ one from before its retained frames, paced from the first frame.
TEST_F(SessionTest, RewindWaitsForTheStepInFlightAndPacesRealtime) {
  auto sink = std::make_shared<FakeSink>();
  auto s = NewFastSession(sink);
  ASSERT_NE(s, nullptr);
  std::vector<SharedFrame> sent;
  int64_t next = 0;
  ReadFast(*loop_, *s, sink.get(), now_, 200, &next, &sent);
  for (auto& f : s->TakeFrames(sink.get(), 100)) {  // the chunks made ahead
    ASSERT_EQ(f->index, next++);
    sent.push_back(std::move(f));
  }
  model::Generator* generator;
  const model::VectorF* control;
  ASSERT_TRUE(s->BeginStep(now_, &generator, &control));
  s->Detach(sink.get(), now_);
  Session::AttachOptions resume;
  resume.pacing = v1::PACING_REALTIME;
  resume.from_frame = 60;
  auto a = s->Attach(sink, resume, now_);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->first_frame_due_ns, now_);
  model::Frame frame;
  ASSERT_TRUE(generator->Step(*control, &frame).ok());
  EXPECT_EQ(s->EndStep(frame, now_, 0), nullptr) << "made before the rewind: not sent";
  // Half a second: frames 60..80 are due; the 10 before 60 are made again, not sent.
  std::vector<SharedFrame> again;
  for (int i = 0; i < 10; ++i) {
    loop_->RunOnce(now_ + kSec / 2);
    for (auto& f : s->TakeFrames(sink.get(), 100)) again.push_back(std::move(f));
  }
  ASSERT_EQ(again.size(), 21u);
  for (size_t i = 0; i < again.size(); ++i) {
    ASSERT_EQ(again[i]->index, static_cast<int64_t>(60 + i));
    ASSERT_EQ(Content(*again[i]), Content(*sent[60 + i])) << "frame " << 60 + i;
  }
}

// The checkpoints reach back resume_window_frames (3,200 here); REALTIME streams, whose client is
// never far behind, make none and let old ones go.
TEST_F(SessionTest, ResumeWindowIsBounded) {
  auto sink = std::make_shared<FakeSink>();
  auto s = NewFastSession(sink);
  ASSERT_NE(s, nullptr);
  std::vector<SharedFrame> sent;
  int64_t next = 0;
  ReadFast(*loop_, *s, sink.get(), now_, 3500, &next, &sent);
  s->Detach(sink.get(), now_);
  const int64_t oldest = s->Info(now_).retained_from();
  EXPECT_GT(oldest, 0);
  EXPECT_GE(s->Info(now_).next_frame() - oldest, 64 * 50 - 50);
  Session::AttachOptions resume = Fast();
  resume.from_frame = oldest - 1;
  EXPECT_EQ(s->Attach(sink, resume, now_).status().code(), absl::StatusCode::kOutOfRange);
  resume.from_frame = oldest;
  ASSERT_TRUE(s->Attach(sink, resume, now_).ok());
  std::vector<SharedFrame> again;
  int64_t resumed = oldest;
  ReadFast(*loop_, *s, sink.get(), now_, 1, &resumed, &again);
  EXPECT_EQ(Content(*again[0]), Content(*sent[oldest]));
  // Streamed REALTIME for longer than the window, the session lets its checkpoints go.
  s->Detach(sink.get(), now_);
  ASSERT_TRUE(s->Attach(sink, {}, now_).ok());
  for (int i = 0; i < 1000 && s->Info(now_).retained_from() < s->Info(now_).next_frame() - 50;
       ++i) {
    loop_->RunOnce(now_ + 100 * kSec);
    Drain(*s, sink.get());
  }
  EXPECT_EQ(s->Info(now_).retained_from(), s->Info(now_).next_frame() - 50);
  s->Detach(sink.get(), now_);

  auto realtime = NewSession();
  ASSERT_TRUE(realtime->Attach(sink, {}, now_).ok());
  loop_->RunOnce(now_ + 4 * kSec);
  while (!Drain(*realtime, sink.get()).empty()) loop_->RunOnce(now_ + 4 * kSec);
  const v1::SessionInfo info = realtime->Info(now_);
  EXPECT_EQ(info.next_frame(), 161);
  EXPECT_EQ(info.retained_from(), 161 - 50);
}

// A client that changes the control every other frame makes the session record that many
// changes to replay; past kMaxRecordedChanges the oldest checkpoints go, so memory stays bounded
// and the window shrinks instead.
TEST_F(SessionTest, RecordedChangesAreBounded) {
  RegistryOptions ro;
  ro.limits.max_frames_per_chunk = 1;
  SessionRegistry registry(&models_, ro, [](const std::string&) {});
  PacingLoop loop(&registry);
  v1::CreateSessionRequest req;
  req.set_model("walkrun");
  auto s = *registry.Create(req, now_);
  auto sink = std::make_shared<FakeSink>();
  ASSERT_TRUE(s->Attach(sink, Fast(), now_).ok());
  std::vector<SharedFrame> sent;
  v1::Control control;
  for (int i = 0; sent.size() < 20000 && i < 100000; ++i) {
    control.set_named(i % 2 ? "run" : "walk");
    ASSERT_TRUE(s->SetControl(control, "set_control", now_).ok());
    loop.RunOnce(now_);
    for (auto& f : s->TakeFrames(sink.get(), 10)) {
      ASSERT_EQ(f->index, static_cast<int64_t>(sent.size()));
      sent.push_back(std::move(f));
    }
  }
  ASSERT_EQ(sent.size(), 20000u);
  s->Detach(sink.get(), now_);
  const v1::SessionInfo info = s->Info(now_);
  const int64_t span = info.next_frame() - info.retained_from();
  EXPECT_GT(info.retained_from(), 0) << "the 65,536-frame window alone would reach frame 0";
  EXPECT_GT(span, ro.limits.retained_frames);
  EXPECT_LE(span, 2 * kMaxRecordedChanges + 65536 / kResumeCheckpoints + 2);
  Session::AttachOptions resume = Fast();
  resume.from_frame = info.retained_from();
  ASSERT_TRUE(s->Attach(sink, resume, now_).ok());
  std::vector<SharedFrame> again;
  int64_t next = info.retained_from();
  ReadFast(loop, *s, sink.get(), now_, 100, &next, &again);
  for (int i = 0; i < 100; ++i) {
    ASSERT_EQ(Content(*again[i]), Content(*sent[info.retained_from() + i])) << i;
  }
}

// Changes scheduled for a frame (at_frame) land on it whatever the pacing: one seed and one
// schedule give the same frames streamed AS_FAST_AS_READ and REALTIME, in frame order however
// they were asked for (at one frame, the one asked for last wins), and a change asked for while
// frames are made ahead of the reader still lands where it was asked.
TEST_F(SessionTest, ScheduledChangesLandOnTheirFrameWhateverThePacing) {
  v1::Control run, walk;
  run.set_named("run");
  walk.set_named("walk");
  v1::Perturb perturb;
  perturb.set_part(v1::BODY_PART_LEFT_LEG);
  perturb.set_delay_frames(20);
  perturb.set_duration_frames(15);
  auto schedule = [&](Session& s) {
    ASSERT_EQ(*s.SetControl(run, "set_control", now_, 100), 100);
    ASSERT_EQ(*s.SetControl(run, "set_control", now_, 30), 30);
    ASSERT_EQ(*s.Perturb(perturb, "perturb", now_, 50), 50);
    ASSERT_EQ(*s.SetControl(run, "set_control", now_, 80), 80);
    ASSERT_EQ(*s.SetControl(walk, "set_control", now_, 80), 80);
    EXPECT_EQ(s.Info(now_).scheduled_changes(), 5);
  };

  auto fast = NewSession(7);
  ASSERT_NE(fast, nullptr);
  schedule(*fast);
  auto fast_sink = std::make_shared<FakeSink>();
  ASSERT_TRUE(fast->Attach(fast_sink, Fast(), now_).ok());
  std::vector<SharedFrame> fast_frames;
  int64_t next = 0;
  ReadFast(*loop_, *fast, fast_sink.get(), now_, 120, &next, &fast_frames);

  auto paced = NewSession(7);
  ASSERT_NE(paced, nullptr);
  schedule(*paced);
  auto paced_sink = std::make_shared<FakeSink>();
  ASSERT_TRUE(paced->Attach(paced_sink, {}, now_).ok());
  std::vector<SharedFrame> paced_frames;
  for (int tick = 0; paced_frames.size() < 120 && tick < 1000; ++tick) {
    loop_->RunOnce(now_ + tick * kSec / 40);
    Drain(*paced, paced_sink.get(), &paced_frames);
  }
  ASSERT_GE(paced_frames.size(), 120u);
  EXPECT_EQ(paced->Info(now_).scheduled_changes(), 0);

  for (int i = 0; i < 120; ++i) {
    ASSERT_EQ(Content(*fast_frames[i]), Content(*paced_frames[i])) << "frame " << i;
    const v1::Frame f = DecodeFrame(*fast_frames[i]);
    const bool running = (i >= 30 && i < 80) || i >= 100;
    EXPECT_EQ(f.control().named(), running ? "run" : "walk") << "frame " << i;
    EXPECT_EQ(f.perturbed(), i >= 50 && i < 65) << "frame " << i;
  }

  // Frames are made ahead of this reader: a change for a made frame is refused, naming the field,
  // and one for a later frame lands on it.
  const int64_t made = fast->Info(now_).next_frame();
  ASSERT_GT(made, next);
  absl::StatusOr<int64_t> late = fast->SetControl(walk, "set_control", now_, made - 1);
  EXPECT_EQ(late.status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_THAT(std::string(late.status().message()), ::testing::HasSubstr("at_frame"));
  ASSERT_EQ(*fast->SetControl(walk, "set_control", now_, made + 10), made + 10);
  const int64_t first = next;
  std::vector<SharedFrame> later;
  ReadFast(*loop_, *fast, fast_sink.get(), now_, static_cast<int>(made + 20 - first), &next,
           &later);
  EXPECT_EQ(DecodeFrame(*later[made + 9 - first]).control().named(), "run");
  EXPECT_EQ(DecodeFrame(*later[made + 10 - first]).control().named(), "walk");
}

TEST_F(SessionTest, SchedulingErrorsNameTheFieldAndChangeNothing) {
  auto s = NewSession();
  ASSERT_NE(s, nullptr);
  v1::Control run;
  run.set_named("run");
  absl::StatusOr<int64_t> r = s->SetControl(run, "set_control", now_, -1);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(r.status().message()), ::testing::HasSubstr("at_frame"));
  v1::Control fly;
  fly.set_named("fly");
  r = s->SetControl(fly, "set_control", now_, 10);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(r.status().message()), ::testing::HasSubstr("set_control.named"));
  v1::Perturb perturb;
  perturb.set_part(v1::BODY_PART_LEFT_LEG);
  perturb.set_delay_frames(0);
  perturb.set_duration_frames(10);
  EXPECT_EQ(s->Perturb(perturb, "perturb", now_, 10).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s->Info(now_).scheduled_changes(), 0);

  for (int i = 0; i < kMaxScheduledChanges; ++i) {
    ASSERT_TRUE(s->SetControl(run, "set_control", now_, 1000000 + i).ok()) << i;
  }
  r = s->SetControl(run, "set_control", now_, 5);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(std::string(r.status().message()), ::testing::HasSubstr("at_frame"));
  EXPECT_EQ(s->Info(now_).scheduled_changes(), kMaxScheduledChanges);
  // A change for now is not scheduled, so the limit does not stop it.
  EXPECT_EQ(*s->SetControl(run, "set_control", now_), 0);
}

TEST_F(SessionTest, SteeringSequencesAreClaimedOncePerSeries) {
  auto s = NewSession();
  ASSERT_NE(s, nullptr);
  auto attach = [&](uint64_t steering_id) {
    auto sink = std::make_shared<FakeSink>();
    Session::AttachOptions options;
    options.steering_id = steering_id;
    EXPECT_TRUE(s->Attach(sink, options, now_).ok());
    return sink;
  };
  auto first = attach(42);
  EXPECT_TRUE(s->ClaimSteering(1));
  EXPECT_TRUE(s->ClaimSteering(2));
  EXPECT_FALSE(s->ClaimSteering(2));  // the same message again
  EXPECT_FALSE(s->ClaimSteering(1));
  EXPECT_TRUE(s->ClaimSteering(0));  // no sequence: never deduplicated
  EXPECT_TRUE(s->ClaimSteering(0));
  s->Detach(first.get(), now_);

  auto resumed = attach(42);  // the same series after a reconnect: resends are claimed already
  EXPECT_FALSE(s->ClaimSteering(2));
  EXPECT_TRUE(s->ClaimSteering(3));
  s->UnclaimSteering(3);  // the request failed: its resend is applied, not acked as done
  EXPECT_TRUE(s->ClaimSteering(3));
  s->UnclaimSteering(2);  // not the latest claim: nothing changes
  EXPECT_FALSE(s->ClaimSteering(3));
  s->Detach(resumed.get(), now_);

  auto other = attach(7);  // another client: its own numbering from 1
  EXPECT_TRUE(s->ClaimSteering(1));
  EXPECT_FALSE(s->ClaimSteering(1));
  s->Detach(other.get(), now_);

  auto plain = attach(0);  // no series: every message applies
  EXPECT_TRUE(s->ClaimSteering(1));
  EXPECT_TRUE(s->ClaimSteering(1));
  s->Detach(plain.get(), now_);
  auto back = attach(7);  // a series is not resumed across an attach of another one
  EXPECT_TRUE(s->ClaimSteering(1));
}

TEST_F(SessionTest, AttachErrors) {
  auto s = NewSession();
  auto sink = std::make_shared<FakeSink>();
  ASSERT_TRUE(s->Attach(sink, {}, now_).ok());
  auto second = s->Attach(std::make_shared<FakeSink>(), {}, now_);
  EXPECT_EQ(second.status().code(), absl::StatusCode::kFailedPrecondition);
  loop_->RunOnce(now_ + 2 * kSec);  // 81 frames due, outbox holds 8
  while (!Drain(*s, sink.get()).empty()) loop_->RunOnce(now_ + 2 * kSec);
  s->Detach(sink.get(), now_ + 2 * kSec);
  const int64_t next = s->Info(now_).next_frame();
  ASSERT_GT(next, 60);  // more than the 50 retained
  Session::AttachOptions opts;
  opts.from_frame = 0;  // fell out of the window
  EXPECT_EQ(s->Attach(sink, opts, now_).status().code(), absl::StatusCode::kOutOfRange);
  opts.from_frame = next + 1;  // the future
  EXPECT_EQ(s->Attach(sink, opts, now_).status().code(), absl::StatusCode::kOutOfRange);
  opts.from_frame = next - 50;  // oldest retained
  EXPECT_TRUE(s->Attach(sink, opts, now_).ok());
}

TEST_F(SessionTest, ControlAppliesFromTheNextGeneratedFrame) {
  auto s = NewSession();
  auto sink = std::make_shared<FakeSink>();
  ASSERT_TRUE(s->Attach(sink, {}, now_).ok());
  loop_->RunOnce(now_ + kSec / 10);  // frames 0..4
  v1::Control run;
  run.set_named("run");
  auto applies = s->SetControl(run, "set_control", now_);
  ASSERT_TRUE(applies.ok());
  EXPECT_EQ(*applies, 5);
  loop_->RunOnce(now_ + kSec / 5);
  for (const auto& encoded : s->TakeFrames(sink.get(), 100)) {
    const v1::Frame f = DecodeFrame(*encoded);
    EXPECT_EQ(f.index(), encoded->index);
    EXPECT_EQ(f.control().named(), f.index() < 5 ? "walk" : "run") << f.index();
    ASSERT_EQ(f.control_weights_size(), 1);
  }
  v1::Control bad;
  bad.set_named("fly");
  EXPECT_THAT(s->SetControl(bad, "set_control", now_).status().message(),
              ::testing::HasSubstr("set_control.named"));
  bad.set_gait(1.5f);
  EXPECT_EQ(s->SetControl(bad, "set_control", now_).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s->SetControl(v1::Control(), "set_control", now_).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// CreateSessionRequest.transition_halflife_s reaches the session's generator: two sessions with
// one seed give the same frames until the switch, where the blended one continues the walking
// pose (its largest joint change is smaller) and the other jumps.
TEST_F(SessionTest, TransitionHalfLifeBlendsTheSwitchFrame) {
  std::vector<std::vector<v1::Frame>> frames(2);
  for (int blended = 0; blended < 2; ++blended) {
    v1::CreateSessionRequest req;
    req.set_model("walkrun");
    req.set_seed(11);
    req.set_transition_halflife_s(blended ? 0.3f : 0.0f);
    auto s = registry_->Create(req, now_);
    ASSERT_TRUE(s.ok()) << s.status();
    auto sink = std::make_shared<FakeSink>();
    ASSERT_TRUE((*s)->Attach(sink, {}, now_).ok());
    loop_->RunOnce(now_ + kSec / 10);  // frames 0..4
    v1::Control run;
    run.set_named("run");
    ASSERT_EQ(*(*s)->SetControl(run, "set_control", now_), 5);
    loop_->RunOnce(now_ + kSec / 5);  // frames 5..8
    for (const auto& encoded : (*s)->TakeFrames(sink.get(), 100)) {
      frames[blended].push_back(DecodeFrame(*encoded));
    }
    (*s)->Detach(sink.get(), now_);
  }
  ASSERT_GE(frames[0].size(), 7u);
  ASSERT_EQ(frames[0].size(), frames[1].size());
  auto largest_change = [](const v1::Frame& a, const v1::Frame& b) {
    float largest = 0;
    for (int i = 0; i < a.joint_angles_deg_size(); ++i) {
      largest = std::max(largest, std::abs(a.joint_angles_deg(i) - b.joint_angles_deg(i)));
    }
    return largest;
  };
  for (int t = 0; t < 5; ++t) EXPECT_EQ(largest_change(frames[0][t], frames[1][t]), 0) << t;
  const float raw_jump = largest_change(frames[0][5], frames[0][4]);
  const float blended_jump = largest_change(frames[1][5], frames[1][4]);
  EXPECT_LT(blended_jump, raw_jump / 2) << "raw " << raw_jump << " blended " << blended_jump;
  EXPECT_GT(largest_change(frames[0][6], frames[1][6]), 0) << "the blend still acts after it";
}

// The session is not locked while a frame is generated: a reader takes frames and a client steers
// meanwhile, and what it changes applies from the frame after the one being stepped, as the
// returned index says. A detach during the step keeps the frame for a resume.
TEST_F(SessionTest, ChangesDuringAStepApplyFromTheNextFrame) {
  auto s = NewSession();
  auto sink = std::make_shared<FakeSink>();
  ASSERT_TRUE(s->Attach(sink, {}, now_).ok());
  loop_->RunOnce(now_ + kSec / 10);  // frames 0..4
  EXPECT_EQ(Drain(*s, sink.get()).size(), 5u);

  auto step = [&](const std::function<void()>& meanwhile) {
    model::Generator* generator;
    const model::VectorF* control;
    if (!s->BeginStep(now_ + kSec, &generator, &control)) return false;
    model::Generator* again;
    EXPECT_FALSE(s->BeginStep(now_ + kSec, &again, &control)) << "claimed twice";
    const model::VectorF pattern = *control;
    meanwhile();
    model::Frame frame;
    std::vector<model::Generator*> generators = {generator};
    std::vector<model::VectorF> controls = {pattern};
    model::BatchStepper stepper;
    EXPECT_TRUE(stepper.Step(generators, controls, absl::MakeSpan(&frame, 1)).ok());
    s->EndStep(frame, now_ + kSec, 0);
    return true;
  };

  v1::Control run;
  run.set_named("run");
  ASSERT_TRUE(step([&] {
    EXPECT_TRUE(s->TakeFrames(sink.get(), 10).empty());  // not blocked, nothing there yet
    auto applies = s->SetControl(run, "set_control", now_);
    ASSERT_TRUE(applies.ok());
    EXPECT_EQ(*applies, 6);  // frame 5 is being stepped with walk
    v1::Perturb perturb;
    perturb.set_part(v1::BODY_PART_LEFT_LEG);
    perturb.set_delay_frames(4);
    perturb.set_duration_frames(3);
    auto perturbed = s->Perturb(perturb, "perturb", now_);
    ASSERT_TRUE(perturbed.ok());
    EXPECT_EQ(*perturbed, 6);
    EXPECT_EQ(s->Info(now_).next_frame(), 5);
  }));
  ASSERT_TRUE(step([] {}));  // frame 6
  std::vector<SharedFrame> frames;
  EXPECT_THAT(Drain(*s, sink.get(), &frames), ::testing::ElementsAre(5, 6));
  EXPECT_EQ(DecodeFrame(*frames[0]).control().named(), "walk");
  EXPECT_FALSE(DecodeFrame(*frames[0]).perturbed());
  EXPECT_EQ(DecodeFrame(*frames[1]).control().named(), "run");
  EXPECT_TRUE(DecodeFrame(*frames[1]).perturbed());

  ASSERT_TRUE(step([&] { EXPECT_EQ(s->Pause(now_), 8); }));  // frame 7 is still made
  EXPECT_FALSE(step([] {}));                                 // then nothing: paused
  s->Resume(now_);
  ASSERT_TRUE(step([&] { s->Detach(sink.get(), now_); }));  // frame 8: retained, not sent
  EXPECT_TRUE(Drain(*s, sink.get()).empty());
  Session::AttachOptions resume;
  resume.from_frame = 7;
  ASSERT_TRUE(s->Attach(sink, resume, now_).ok());
  EXPECT_THAT(Drain(*s, sink.get()), ::testing::ElementsAre(7, 8));
  // Paused and resumed within one step: the schedule restarts at the frame being stepped.
  ASSERT_TRUE(step([&] {
    EXPECT_EQ(s->Pause(now_), 10);
    EXPECT_EQ(s->Resume(now_), 9);
  }));
}

TEST_F(SessionTest, PauseStopsGenerationAndResumeRestartsTheSchedule) {
  auto s = NewSession();
  auto sink = std::make_shared<FakeSink>();
  ASSERT_TRUE(s->Attach(sink, {}, now_).ok());
  loop_->RunOnce(now_);
  Drain(*s, sink.get());
  s->Pause(now_);
  loop_->RunOnce(now_ + 5 * kSec);
  EXPECT_TRUE(Drain(*s, sink.get()).empty());
  s->Resume(now_ + 5 * kSec);
  loop_->RunOnce(now_ + 5 * kSec);
  EXPECT_EQ(Drain(*s, sink.get()).size(), 1u);  // no burst for the paused time
}

TEST_F(SessionTest, RegistryLimitsEvictionAndShutdown) {
  auto a = NewSession(1);
  auto b = NewSession(2);
  auto c = NewSession(3);
  v1::CreateSessionRequest req;
  req.set_model("walkrun");
  EXPECT_EQ(registry_->Create(req, now_).status().code(), absl::StatusCode::kResourceExhausted);
  req.set_model("nope");
  EXPECT_EQ(registry_->Create(req, now_).status().code(), absl::StatusCode::kNotFound);
  req.set_model("../etc/passwd");
  EXPECT_EQ(registry_->Create(req, now_).status().code(), absl::StatusCode::kInvalidArgument);
  req.set_model("walkrun");
  req.set_start_clip("no-such-clip");
  EXPECT_EQ(registry_->Create(req, now_).status().code(), absl::StatusCode::kResourceExhausted);

  auto sink = std::make_shared<FakeSink>();
  ASSERT_TRUE(a->Attach(sink, {}, now_).ok());
  EXPECT_EQ(registry_->EvictIdle(now_ + 5 * kSec), 0);
  EXPECT_EQ(registry_->EvictIdle(now_ + 11 * kSec), 2);  // b, c; a is attached
  EXPECT_EQ(registry_->Get(b->id()).status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(registry_->Get(a->id()).ok());
  ASSERT_TRUE(registry_->Close(a->id()).ok());
  EXPECT_EQ(sink->ended.code(), absl::StatusCode::kCancelled);

  auto d = NewSession(4);
  auto sink2 = std::make_shared<FakeSink>();
  ASSERT_TRUE(d->Attach(sink2, {}, now_).ok());
  registry_->Shutdown(absl::UnavailableError("server shutting down"));
  EXPECT_EQ(sink2->ended.code(), absl::StatusCode::kUnavailable);
  req.set_start_clip("");
  EXPECT_EQ(registry_->Create(req, now_).status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(log_, ::testing::Contains(::testing::HasSubstr("evict")));
  EXPECT_THAT(log_, ::testing::Contains(::testing::HasSubstr("create")));
}

// A stream that got the session before it was evicted cannot attach to it afterwards (it would
// wait for frames that never come): eviction marks it closed in the same step as it finds it idle.
TEST_F(SessionTest, AnEvictedSessionCannotBeAttached) {
  auto s = NewSession();
  ASSERT_NE(s, nullptr);
  absl::StatusOr<std::shared_ptr<Session>> got = registry_->Get(s->id());
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(registry_->EvictIdle(now_ + 11 * kSec), 1);
  auto sink = std::make_shared<FakeSink>();
  EXPECT_EQ((*got)->Attach(sink, {}, now_).status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE((*got)->closed());
}

// UpdateControl looks the session up, then steers it: an eviction in between must not be
// acknowledged as a change to a session that is gone (it was OK with applies_from_frame).
TEST_F(SessionTest, AnEvictedSessionCannotBeSteered) {
  auto s = NewSession();
  ASSERT_NE(s, nullptr);
  absl::StatusOr<std::shared_ptr<Session>> got = registry_->Get(s->id());
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(registry_->EvictIdle(now_ + 11 * kSec), 1);
  v1::Control run;
  run.set_named("run");
  for (const std::optional<int64_t> at : {std::optional<int64_t>(), std::optional<int64_t>(30)}) {
    EXPECT_EQ((*got)->SetControl(run, "control", now_ + 11 * kSec, at).status().code(),
              absl::StatusCode::kNotFound);
  }
  v1::Perturb perturb;
  perturb.set_part(v1::BODY_PART_LEFT_LEG);
  perturb.set_delay_frames(4);
  perturb.set_duration_frames(10);
  EXPECT_EQ((*got)->Perturb(perturb, "perturb", now_ + 11 * kSec).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ((*got)->Info(now_).scheduled_changes(), 0);
}

// A perturbation the session's seed clip cannot replay is refused when it arrives, naming the
// field, not acknowledged and then dropped.
TEST_F(SessionTest, APerturbationTheSeedClipCannotReplayIsRefused) {
  auto s = NewSession();
  ASSERT_NE(s, nullptr);
  v1::Perturb perturb;
  perturb.set_part(v1::BODY_PART_LEFT_LEG);
  perturb.set_delay_frames(4);
  perturb.set_duration_frames(100000);
  for (const std::optional<int64_t> at : {std::optional<int64_t>(), std::optional<int64_t>(30)}) {
    absl::StatusOr<int64_t> r = s->Perturb(perturb, "perturb", now_, at);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(r.status().message()), ::testing::HasSubstr("perturb.duration_frames"));
    EXPECT_THAT(std::string(r.status().message()), ::testing::HasSubstr("too short"));
  }
  EXPECT_EQ(s->Info(now_).scheduled_changes(), 0);
}

// A perturbation replaces one still running (the generator replays one part at a time), and the
// frames' `perturbed` flag ends with the later one.
TEST_F(SessionTest, ALaterPerturbationReplacesOneStillRunning) {
  auto sink = std::make_shared<FakeSink>();
  auto s = NewFastSession(sink);
  ASSERT_NE(s, nullptr);
  std::vector<SharedFrame> frames;
  auto make_until = [&](size_t n) {
    for (int i = 0; i < 1000 && frames.size() < n; ++i) {
      loop_->RunOnce(now_);
      Drain(*s, sink.get(), &frames);
    }
    return frames.size() >= n;
  };
  ASSERT_TRUE(make_until(10));
  v1::Perturb perturb;
  perturb.set_part(v1::BODY_PART_LEFT_LEG);
  perturb.set_delay_frames(4);
  perturb.set_duration_frames(40);
  absl::StatusOr<int64_t> first = s->Perturb(perturb, "perturb", now_);
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_TRUE(make_until(static_cast<size_t>(*first) + 10));
  perturb.set_duration_frames(3);
  absl::StatusOr<int64_t> second = s->Perturb(perturb, "perturb", now_);
  ASSERT_TRUE(second.ok()) << second.status();
  ASSERT_TRUE(make_until(static_cast<size_t>(*first) + 60));
  for (const SharedFrame& f : frames) {
    const bool expected = (f->index >= *first && f->index < *second) ||
                          (f->index >= *second && f->index < *second + 3);
    EXPECT_EQ(DecodeFrame(*f).perturbed(), expected) << f->index;
  }
}

// A paused session resumed while it makes frames again after a rewind (an attach from before
// its retained frames): the schedule restarts at the first frame the stream gets, not at the
// checkpoint, whose frames are not sent and so not paced.
TEST_F(SessionTest, ResumeDuringARewindAnchorsTheScheduleAtTheFirstFrameSent) {
  auto sink = std::make_shared<FakeSink>();
  auto s = NewFastSession(sink);
  ASSERT_NE(s, nullptr);
  std::vector<SharedFrame> sent;
  int64_t next = 0;
  ReadFast(*loop_, *s, sink.get(), now_, 180, &next, &sent);
  s->Pause(now_);
  s->Detach(sink.get(), now_);
  ASSERT_GE(next, 180);  // 50 retained: 123 is made again, from the checkpoint at 100
  auto sink2 = std::make_shared<FakeSink>();
  Session::AttachOptions resume;  // REALTIME
  resume.from_frame = 123;
  auto a = s->Attach(sink2, resume, now_);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(s->Resume(now_), 123);
}

TEST_F(SessionTest, CreateValidatesFields) {
  v1::CreateSessionRequest req;
  req.set_model("walkrun");
  req.set_start_clip("no-such-clip");
  EXPECT_THAT(registry_->Create(req, now_).status().message(), ::testing::HasSubstr("start_clip"));
  req.clear_start_clip();
  req.set_init_noise(-1);
  EXPECT_THAT(registry_->Create(req, now_).status().message(), ::testing::HasSubstr("init_noise"));
  req.set_init_noise(0);
  req.set_feedback_noise(std::nanf(""));
  EXPECT_THAT(registry_->Create(req, now_).status().message(),
              ::testing::HasSubstr("feedback_noise"));
  req.clear_feedback_noise();
  for (float bad : {-0.1f, 1.5f, std::nanf("")}) {
    req.set_feedback_sampling(bad);
    absl::StatusOr<std::shared_ptr<Session>> r = registry_->Create(req, now_);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_THAT(r.status().message(), ::testing::HasSubstr("feedback_sampling")) << bad;
  }
  req.clear_feedback_sampling();
  for (float bad : {-0.1f, 10.5f, std::nanf("")}) {
    req.set_transition_halflife_s(bad);
    absl::StatusOr<std::shared_ptr<Session>> r = registry_->Create(req, now_);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_THAT(r.status().message(), ::testing::HasSubstr("transition_halflife_s")) << bad;
  }
  req.clear_transition_halflife_s();
  req.mutable_initial_control()->mutable_mix()->add_weights()->set_name("walk");
  req.mutable_initial_control()->mutable_mix()->add_weights()->set_name("walk");
  EXPECT_THAT(registry_->Create(req, now_).status().message(),
              ::testing::HasSubstr("initial_control.mix.weights"));
}

// Noise above the generator's limit is refused naming the field; the generator's own message
// named neither, as "start_clip/start_frame".
TEST_F(SessionTest, NoiseAboveTheGeneratorsLimitIsRefusedNamingTheField) {
  v1::CreateSessionRequest req;
  req.set_model("walkrun");
  req.set_init_noise(10.5f);
  absl::StatusOr<std::shared_ptr<Session>> r = registry_->Create(req, now_);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(r.status().message()), ::testing::StartsWith("init_noise: "));
  EXPECT_THAT(r.status().message(), ::testing::HasSubstr("[0, 10]"));
  req.set_init_noise(10);
  EXPECT_TRUE(registry_->Create(req, now_).ok()) << "10 is the limit, included";
  req.set_init_noise(0);
  req.set_feedback_noise(11);
  r = registry_->Create(req, now_);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(r.status().message()), ::testing::StartsWith("feedback_noise: "));
  req.set_feedback_noise(std::numeric_limits<float>::infinity());
  EXPECT_THAT(std::string(registry_->Create(req, now_).status().message()),
              ::testing::StartsWith("feedback_noise: "));
}

// start_frame 0 means the model's order; 1 to order - 1 has no past to start from and is refused,
// not silently moved to the order.
TEST_F(SessionTest, AStartFrameBeforeTheModelsOrderIsRefused) {
  const int order = testing::WalkRunModel()->crbm.order;
  ASSERT_GE(order, 2);
  v1::CreateSessionRequest req;
  req.set_model("walkrun");
  for (int bad : {1, order - 1, -1}) {
    req.set_start_frame(bad);
    absl::StatusOr<std::shared_ptr<Session>> r = registry_->Create(req, now_);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_THAT(std::string(r.status().message()), ::testing::StartsWith("start_frame: ")) << bad;
  }
  // 0 and the order itself start from the same frame: the same seed gives the same first frames.
  std::vector<std::vector<float>> first_frames;  // their joint angles
  for (int start : {0, order}) {
    req.set_start_frame(start);
    req.set_seed(3);
    absl::StatusOr<std::shared_ptr<Session>> s = registry_->Create(req, now_);
    ASSERT_TRUE(s.ok()) << start << ": " << s.status();
    auto sink = std::make_shared<FakeSink>();
    Session::AttachOptions fast;
    fast.pacing = v1::PACING_AS_FAST_AS_READ;
    ASSERT_TRUE((*s)->Attach(sink, fast, now_).ok());
    loop_->RunOnce(now_);
    std::vector<SharedFrame> frames = (*s)->TakeFrames(sink.get(), 1);
    ASSERT_EQ(frames.size(), 1u);
    const v1::Frame f = DecodeFrame(*frames[0]);
    first_frames.emplace_back(f.joint_angles_deg().begin(), f.joint_angles_deg().end());
    ASSERT_TRUE(registry_->Close((*s)->id()).ok());
  }
  EXPECT_EQ(first_frames[0], first_frames[1]);
}

TEST(ModelNameTest, RejectsAnythingThatCouldLeaveTheDirectory) {
  for (const char* bad :
       {"", "..", "../x", "a/b", "/abs", ".hidden", "a..b", "a\\b", "a b", "a\nb"}) {
    EXPECT_FALSE(ValidateModelName(bad).ok()) << bad;
  }
  for (const char* good : {"walkrun", "default-v1.2", "m_3"}) {
    EXPECT_TRUE(ValidateModelName(good).ok()) << good;
  }
}

}  // namespace
}  // namespace tdbn::server
