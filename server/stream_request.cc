#include "server/stream_request.h"

#include <set>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"

namespace tdbn::server {
namespace {

absl::Status Invalid(absl::string_view field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

absl::Status ValidateAttach(const v1::Attach& attach, const std::string& field) {
  if (attach.session_id().empty()) return Invalid(absl::StrCat(field, ".session_id"), "required");
  if (attach.pacing() != v1::PACING_UNSPECIFIED && attach.pacing() != v1::PACING_REALTIME &&
      attach.pacing() != v1::PACING_AS_FAST_AS_READ) {
    return Invalid(absl::StrCat(field, ".pacing"),
                   absl::StrCat("unknown pacing ", attach.pacing()));
  }
  if (attach.has_from_frame() && attach.from_frame() < 0) {
    return Invalid(absl::StrCat(field, ".from_frame"),
                   absl::StrCat("must be >= 0, got ", attach.from_frame()));
  }
  return absl::OkStatus();
}

bool IsSteering(v1::StreamMotionRequest::KindCase kind) {
  return kind == v1::StreamMotionRequest::kSetControl ||
         kind == v1::StreamMotionRequest::kPerturb || kind == v1::StreamMotionRequest::kPause ||
         kind == v1::StreamMotionRequest::kResume;
}

// at_frame schedules a change; only set_control and perturb are changes that can wait for a frame.
absl::Status ValidateAtFrame(const v1::StreamMotionRequest& request, absl::string_view prefix) {
  if (!request.has_at_frame()) return absl::OkStatus();
  const auto kind = request.kind_case();
  if (kind == v1::StreamMotionRequest::kSetControl || kind == v1::StreamMotionRequest::kPerturb) {
    return absl::OkStatus();
  }
  return Invalid(absl::StrCat(prefix, "at_frame"), "only set_control and perturb can be scheduled");
}

}  // namespace

absl::Status ValidateAttachMessage(const v1::StreamMotionRequest& request) {
  if (absl::Status s = ValidateAtFrame(request, ""); !s.ok()) return s;
  if (request.kind_case() == v1::StreamMotionRequest::kAttach) {
    return ValidateAttach(request.attach(), "attach");
  }
  if (request.kind_case() != v1::StreamMotionRequest::kAttachMany) {
    return Invalid("attach", "the first message must be attach or attach_many");
  }
  const v1::AttachMany& many = request.attach_many();
  const int n = many.sessions_size();
  if (n < 1 || n > kMaxSessionsPerStream) {
    return Invalid("attach_many.sessions",
                   absl::StrCat("needs 1 to ", kMaxSessionsPerStream, " sessions, got ", n));
  }
  std::set<absl::string_view> ids;
  for (int i = 0; i < n; ++i) {
    const std::string field = absl::StrCat("attach_many.sessions[", i, "]");
    if (absl::Status s = ValidateAttach(many.sessions(i), field); !s.ok()) return s;
    if (!ids.insert(many.sessions(i).session_id()).second) {
      return Invalid(absl::StrCat(field, ".session_id"),
                     "the session is already in this attach_many");
    }
  }
  return absl::OkStatus();
}

absl::Status SteeringRequests(const v1::StreamMotionRequest& request,
                              std::vector<const v1::StreamMotionRequest*>* out) {
  out->clear();
  const auto kind = request.kind_case();
  if (kind == v1::StreamMotionRequest::kAttach || kind == v1::StreamMotionRequest::kAttachMany) {
    return absl::FailedPreconditionError("attach: already attached");
  }
  if (absl::Status s = ValidateAtFrame(request, ""); !s.ok()) return s;
  if (IsSteering(kind)) {
    out->push_back(&request);
    return absl::OkStatus();
  }
  if (kind != v1::StreamMotionRequest::kSteerMany) {
    return Invalid("kind", "one of set_control, perturb, pause, resume, steer_many is required");
  }
  if (request.slot() != 0) {
    return Invalid("slot", "must be 0 on steer_many: each of its requests names its own slot");
  }
  if (request.sequence() != 0) {
    return Invalid("sequence",
                   "must be 0 on steer_many: each of its requests carries its own sequence");
  }
  const auto& requests = request.steer_many().requests();
  if (requests.empty() || requests.size() > kMaxSteeringPerMessage) {
    return Invalid("steer_many.requests", absl::StrCat("needs 1 to ", kMaxSteeringPerMessage,
                                                       " requests, got ", requests.size()));
  }
  out->reserve(requests.size());
  for (int i = 0; i < requests.size(); ++i) {
    if (!IsSteering(requests[i].kind_case())) {
      return Invalid(absl::StrCat("steer_many.requests[", i, "]"),
                     "must be one of set_control, perturb, pause, resume");
    }
    if (absl::Status s =
            ValidateAtFrame(requests[i], absl::StrCat("steer_many.requests[", i, "]."));
        !s.ok()) {
      return s;
    }
    out->push_back(&requests[i]);
  }
  return absl::OkStatus();
}

std::string SteeringField(const v1::StreamMotionRequest& request, int index) {
  if (request.kind_case() != v1::StreamMotionRequest::kSteerMany) return "";
  return absl::StrCat("steer_many.requests[", index, "].");
}

absl::Status WithSteeringField(const v1::StreamMotionRequest& request, int index,
                               absl::Status status) {
  if (status.ok() || request.kind_case() != v1::StreamMotionRequest::kSteerMany) return status;
  return absl::Status(status.code(), absl::StrCat(SteeringField(request, index), status.message()));
}

}  // namespace tdbn::server
