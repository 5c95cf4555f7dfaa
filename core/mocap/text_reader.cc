#include "core/mocap/text_reader.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>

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

absl::string_view StripComment(absl::string_view line) { return line.substr(0, line.find('#')); }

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

namespace {

// A leading '+' is allowed (C's strtod takes it, from_chars does not), but only before a digit or
// a point: "+-5" is not a number.
bool StripPlus(absl::string_view* token) {
  if (token->empty() || (*token)[0] != '+') return true;
  token->remove_prefix(1);
  return token->empty() || (*token)[0] != '-';
}

// Whether a well-formed decimal that from_chars found out of double's range is too small (rather
// than too large): the decimal exponent of its first significant digit is negative. from_chars
// leaves the value unset on a range error, so this is read from the text.
bool IsUnderflow(absl::string_view token) {
  const size_t e = token.find_first_of("eE");
  const absl::string_view mantissa = token.substr(0, e);
  long long exponent = 0;
  if (e != absl::string_view::npos) {
    absl::string_view x = token.substr(e + 1);
    if (!x.empty() && x[0] == '+') x.remove_prefix(1);
    auto [ptr, ec] = std::from_chars(x.data(), x.data() + x.size(), exponent);
    // An exponent beyond long long decides on its own.
    if (ec == std::errc::result_out_of_range) return !x.empty() && x[0] == '-';
  }
  const size_t point = std::min(mantissa.find('.'), mantissa.size());
  const size_t first = mantissa.find_first_of("123456789");
  if (first == absl::string_view::npos) return true;  // zero, never out of range
  const long long lead = first < point ? static_cast<long long>(point - first - 1)
                                       : -static_cast<long long>(first - point);
  // Far beyond any token's length, the exponent alone decides (and lead + exponent cannot wrap).
  if (exponent < std::numeric_limits<long long>::min() / 2) return true;
  if (exponent > std::numeric_limits<long long>::max() / 2) return false;
  return lead + exponent < 0;
}

}  // namespace

bool ParseNumber(absl::string_view token, double* value) {
  if (!StripPlus(&token) || token.empty()) return false;
  double v = 0;
  auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
  if (ptr != token.data() + token.size()) return false;
  if (ec == std::errc::result_out_of_range && IsUnderflow(token)) {
    // Nearer to 0 than the smallest double, e.g. 1e-400 from a writer with wider floats.
    v = token[0] == '-' ? -0.0 : 0.0;
  } else if (ec != std::errc()) {
    return false;
  }
  if (!std::isfinite(v) || std::abs(v) > kMaxMagnitude) return false;
  *value = v;
  return true;
}

bool ParseInt(absl::string_view token, long lo, long hi, long* value) {
  if (!StripPlus(&token)) return false;
  long v = 0;
  auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
  if (token.empty() || ec != std::errc() || ptr != token.data() + token.size()) return false;
  if (v < lo || v > hi) return false;
  *value = v;
  return true;
}

}  // namespace tdbn::mocap
