#include "client/transient.h"

#include "absl/strings/match.h"

namespace tdbn::client {

bool IsTransient(const grpc::Status& status) {
  if (status.error_code() == grpc::StatusCode::UNAVAILABLE) return true;
  if (status.error_code() != grpc::StatusCode::INTERNAL &&
      status.error_code() != grpc::StatusCode::UNKNOWN) {
    return false;
  }
  for (const char* needle :
       {"Stream removed", "reset", "Socket closed", "RST_STREAM", "GOAWAY", "Broken pipe", "EOF"}) {
    if (absl::StrContains(status.error_message(), needle)) return true;
  }
  return false;
}

bool EndedByStallTimeout(const grpc::Status& status) {
  return status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED;
}

bool IsResumable(const grpc::Status& status) {
  return IsTransient(status) || EndedByStallTimeout(status);
}

}  // namespace tdbn::client
