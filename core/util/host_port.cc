#include "core/util/host_port.h"

#include <algorithm>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/strip.h"

namespace tdbn::util {

absl::StatusOr<HostPort> SplitHostPort(absl::string_view address) {
  HostPort out;
  if (absl::StartsWith(address, "[")) {
    const size_t close = address.find(']');
    if (close == absl::string_view::npos) {
      return absl::InvalidArgumentError("no ']' after '['");
    }
    out.bracketed = true;
    out.host = address.substr(1, close - 1);
    absl::string_view rest = address.substr(close + 1);
    if (rest.empty()) return out;
    if (!absl::ConsumePrefix(&rest, ":")) {
      return absl::InvalidArgumentError("expected ':PORT' after ']'");
    }
    out.has_port = true;
    out.port = rest;
    return out;
  }
  const size_t colon = address.rfind(':');
  if (colon == absl::string_view::npos) {
    out.host = address;
    return out;
  }
  out.host = address.substr(0, colon);
  out.port = address.substr(colon + 1);
  out.has_port = true;
  return out;
}

std::optional<int> ParsePortNumber(absl::string_view port) {
  int value = 0;
  if (port.empty() || port.size() > 5 ||
      !std::all_of(port.begin(), port.end(), [](char c) { return absl::ascii_isdigit(c); }) ||
      !absl::SimpleAtoi(port, &value) || value > 65535) {
    return std::nullopt;
  }
  return value;
}

}  // namespace tdbn::util
