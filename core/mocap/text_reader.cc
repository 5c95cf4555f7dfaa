#include "core/mocap/text_reader.h"

#include <charconv>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace tdbn::mocap {

TextReader::TextReader(absl::string_view text, absl::string_view filename)
    : text_(text), filename_(filename) {}

bool TextReader::Next(absl::string_view* line) {
  if (!status_.ok() || pos_ >= text_.size()) return false;
  size_t end = text_.find('\n', pos_);
  if (end == absl::string_view::npos) end = text_.size();
  ++line_number_;
  absl::string_view l = text_.substr(pos_, end - pos_);
  pos_ = end + 1;
  if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
  if (l.size() > kMaxLineBytes) {
    status_ = Error(absl::StrCat("line longer than ", kMaxLineBytes, " bytes"));
    return false;
  }
  *line = l;
  return true;
}

absl::Status TextReader::ErrorAt(int line, absl::string_view message) const {
  return absl::InvalidArgumentError(absl::StrCat(filename_, ":", line, ": ", message));
}

void TokensInto(absl::string_view line, std::vector<absl::string_view>* tokens) {
  tokens->clear();
  size_t i = 0;
  const size_t n = line.size();
  while (i < n) {
    while (i < n && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r' || line[i] == '\f' ||
                     line[i] == '\v')) {
      ++i;
    }
    size_t start = i;
    while (i < n && !(line[i] == ' ' || line[i] == '\t' || line[i] == '\r' || line[i] == '\f' ||
                      line[i] == '\v')) {
      ++i;
    }
    if (i > start) tokens->push_back(line.substr(start, i - start));
  }
}

std::vector<absl::string_view> Tokens(absl::string_view line) {
  std::vector<absl::string_view> tokens;
  TokensInto(line, &tokens);
  return tokens;
}

bool ParseNumber(absl::string_view token, double* value) {
  if (!token.empty() && token[0] == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  double v = 0;
  auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
  if (ec != std::errc() || ptr != token.data() + token.size()) return false;
  if (!std::isfinite(v) || std::abs(v) > kMaxMagnitude) return false;
  *value = v;
  return true;
}

bool ParseInt(absl::string_view token, long lo, long hi, long* value) {
  if (!token.empty() && token[0] == '+') token.remove_prefix(1);
  long v = 0;
  auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
  if (token.empty() || ec != std::errc() || ptr != token.data() + token.size()) return false;
  if (v < lo || v > hi) return false;
  *value = v;
  return true;
}

}  // namespace tdbn::mocap
