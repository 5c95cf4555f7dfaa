// SteeringRequests: which messages after the attach are steering, and how a steer_many flattens.
#include "server/stream_request.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace tdbn::server {
namespace {

using ::testing::HasSubstr;

v1::StreamMotionRequest SetControl(uint32_t slot, uint64_t sequence, const char* named) {
  v1::StreamMotionRequest r;
  r.set_slot(slot);
  r.set_sequence(sequence);
  r.mutable_set_control()->set_named(named);
  return r;
}

TEST(SteeringRequestsTest, ASingleSteeringMessageIsItself) {
  std::vector<const v1::StreamMotionRequest*> out = {nullptr, nullptr};
  const v1::StreamMotionRequest r = SetControl(2, 5, "run");
  ASSERT_TRUE(SteeringRequests(r, &out).ok());
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0], &r);
  EXPECT_EQ(SteeringField(r, 0), "");
  v1::StreamMotionRequest pause;
  pause.mutable_pause();
  ASSERT_TRUE(SteeringRequests(pause, &out).ok());
  EXPECT_EQ(out.size(), 1u);
}

TEST(SteeringRequestsTest, SteerManyFlattensInOrderKeepingEachSlotAndSequence) {
  v1::StreamMotionRequest many;
  *many.mutable_steer_many()->add_requests() = SetControl(0, 1, "run");
  many.mutable_steer_many()->add_requests()->mutable_perturb()->set_delay_frames(3);
  *many.mutable_steer_many()->add_requests() = SetControl(7, 0, "walk");
  std::vector<const v1::StreamMotionRequest*> out;
  ASSERT_TRUE(SteeringRequests(many, &out).ok());
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[0]->slot(), 0u);
  EXPECT_EQ(out[0]->sequence(), 1u);
  EXPECT_TRUE(out[1]->has_perturb());
  EXPECT_EQ(out[2]->slot(), 7u);
  EXPECT_EQ(out[2]->set_control().named(), "walk");
  EXPECT_EQ(SteeringField(many, 2), "steer_many.requests[2].");
}

TEST(SteeringRequestsTest, WithSteeringFieldNamesTheRequestInASteerMany) {
  const absl::Status bad = absl::InvalidArgumentError("set_control.named: unknown control");
  v1::StreamMotionRequest many;
  *many.mutable_steer_many()->add_requests() = SetControl(0, 0, "run");
  *many.mutable_steer_many()->add_requests() = SetControl(0, 0, "fly");
  const absl::Status named = WithSteeringField(many, 1, bad);
  EXPECT_EQ(named.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(named.message(), "steer_many.requests[1].set_control.named: unknown control");
  EXPECT_EQ(WithSteeringField(SetControl(0, 0, "fly"), 0, bad), bad);
  EXPECT_TRUE(WithSteeringField(many, 0, absl::OkStatus()).ok());
}

TEST(SteeringRequestsTest, RejectsWhatIsNotSteeringNamingTheField) {
  std::vector<const v1::StreamMotionRequest*> out;
  struct Case {
    v1::StreamMotionRequest request;
    absl::StatusCode code;
    const char* field;
  };
  std::vector<Case> cases;
  {
    Case c{{}, absl::StatusCode::kFailedPrecondition, "attach"};
    c.request.mutable_attach()->set_session_id("s");
    cases.push_back(c);
  }
  cases.push_back({{}, absl::StatusCode::kInvalidArgument, "kind"});  // nothing set
  {
    Case c{{}, absl::StatusCode::kInvalidArgument, "steer_many.requests"};
    c.request.mutable_steer_many();  // empty
    cases.push_back(c);
  }
  {
    Case c{{}, absl::StatusCode::kInvalidArgument, "steer_many.requests[1]"};
    *c.request.mutable_steer_many()->add_requests() = SetControl(0, 0, "run");
    c.request.mutable_steer_many()->add_requests()->mutable_attach()->set_session_id("s");
    cases.push_back(c);
  }
  {
    Case c{{}, absl::StatusCode::kInvalidArgument, "steer_many.requests[0]"};
    c.request.mutable_steer_many()->add_requests()->mutable_steer_many();  // nested
    cases.push_back(c);
  }
  {
    Case c{{}, absl::StatusCode::kInvalidArgument, "sequence"};
    *c.request.mutable_steer_many()->add_requests() = SetControl(0, 0, "run");
    c.request.set_sequence(9);
    cases.push_back(c);
  }
  {
    Case c{{}, absl::StatusCode::kInvalidArgument, "slot"};
    *c.request.mutable_steer_many()->add_requests() = SetControl(0, 0, "run");
    c.request.set_slot(1);
    cases.push_back(c);
  }
  {
    Case c{{}, absl::StatusCode::kInvalidArgument, "needs 1 to 16384"};
    for (int i = 0; i <= kMaxSteeringPerMessage; ++i) {
      *c.request.mutable_steer_many()->add_requests() = SetControl(0, 0, "run");
    }
    cases.push_back(c);
  }
  for (const Case& c : cases) {
    const absl::Status s = SteeringRequests(c.request, &out);
    EXPECT_EQ(s.code(), c.code) << c.field << ": " << s;
    EXPECT_THAT(std::string(s.message()), HasSubstr(c.field));
  }
}

// at_frame schedules a change: set_control and perturb may carry it (alone or in a steer_many),
// nothing else may, and the error names where it was.
TEST(SteeringRequestsTest, OnlyChangesCanBeScheduled) {
  std::vector<const v1::StreamMotionRequest*> out;
  v1::StreamMotionRequest control = SetControl(0, 0, "run");
  control.set_at_frame(120);
  EXPECT_TRUE(SteeringRequests(control, &out).ok());
  v1::StreamMotionRequest perturb;
  perturb.mutable_perturb()->set_delay_frames(3);
  perturb.set_at_frame(0);
  EXPECT_TRUE(SteeringRequests(perturb, &out).ok());

  v1::StreamMotionRequest pause;
  pause.mutable_pause();
  pause.set_at_frame(120);
  absl::Status s = SteeringRequests(pause, &out);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr("at_frame"));

  v1::StreamMotionRequest many;
  *many.mutable_steer_many()->add_requests() = control;
  v1::StreamMotionRequest* resume = many.mutable_steer_many()->add_requests();
  resume->mutable_resume();
  resume->set_at_frame(5);
  s = SteeringRequests(many, &out);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr("steer_many.requests[1].at_frame"));
  resume->clear_at_frame();
  EXPECT_TRUE(SteeringRequests(many, &out).ok());
  many.set_at_frame(5);
  EXPECT_EQ(SteeringRequests(many, &out).code(), absl::StatusCode::kInvalidArgument);

  v1::StreamMotionRequest attach;
  attach.mutable_attach()->set_session_id("s");
  attach.set_at_frame(5);
  s = ValidateAttachMessage(attach);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr("at_frame"));
}

}  // namespace
}  // namespace tdbn::server
