#include "client/steering.h"

#include "absl/random/random.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/model/perturb_limits.h"

namespace tdbn::client {
namespace {

absl::Status SetAtFrame(absl::string_view method, std::optional<int64_t> at_frame,
                        v1::StreamMotionRequest* request) {
  if (!at_frame.has_value()) return absl::OkStatus();
  if (*at_frame < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(method, ": at_frame must be >= 0, got ", *at_frame));
  }
  request->set_at_frame(*at_frame);
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<v1::StreamMotionRequest> SetControlRequest(const v1::Control& control,
                                                          std::optional<int64_t> at_frame) {
  if (control.kind_case() == v1::Control::KIND_NOT_SET) {
    return absl::InvalidArgumentError("SetControl: control has no kind set");
  }
  v1::StreamMotionRequest request;
  *request.mutable_set_control() = control;
  if (absl::Status s = SetAtFrame("SetControl", at_frame, &request); !s.ok()) return s;
  return request;
}

absl::StatusOr<v1::StreamMotionRequest> PerturbRequest(v1::BodyPart part, int delay_frames,
                                                       int duration_frames,
                                                       std::optional<int64_t> at_frame) {
  if (part == v1::BODY_PART_UNSPECIFIED) {
    return absl::InvalidArgumentError("Perturb: body part unspecified");
  }
  // The server would end the stream over either.
  if (delay_frames < model::kMinPerturbDelayFrames ||
      delay_frames > model::kMaxPerturbDelayFrames) {
    return absl::InvalidArgumentError(absl::StrCat("Perturb: delay_frames ", delay_frames,
                                                   " is not in [", model::kMinPerturbDelayFrames,
                                                   ", ", model::kMaxPerturbDelayFrames, "]"));
  }
  if (duration_frames < model::kMinPerturbDurationFrames ||
      duration_frames > model::kMaxPerturbDurationFrames) {
    return absl::InvalidArgumentError(absl::StrCat("Perturb: duration_frames ", duration_frames,
                                                   " is not in [", model::kMinPerturbDurationFrames,
                                                   ", ", model::kMaxPerturbDurationFrames, "]"));
  }
  v1::StreamMotionRequest request;
  request.mutable_perturb()->set_part(part);
  request.mutable_perturb()->set_delay_frames(delay_frames);
  request.mutable_perturb()->set_duration_frames(duration_frames);
  if (absl::Status s = SetAtFrame("Perturb", at_frame, &request); !s.ok()) return s;
  return request;
}

uint64_t NewSteeringId() { return absl::Uniform<uint64_t>(absl::BitGen(), 1, UINT64_MAX); }

absl::Status TooMuchUnackedSteering(size_t unacked) {
  return absl::ResourceExhaustedError(
      absl::StrCat(unacked,
                   " steering messages not yet acknowledged: the server has stopped "
                   "reading them (is the stream being read?)"));
}

}  // namespace tdbn::client
