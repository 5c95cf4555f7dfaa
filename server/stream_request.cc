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

}  // namespace

absl::Status ValidateAttachMessage(const v1::StreamMotionRequest& request) {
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

}  // namespace tdbn::server
