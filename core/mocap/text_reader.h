// Line-by-line reading of mocap text formats (ASF, AMC, BVH): LF or CRLF, line numbers for
// "file:line: message" errors, a per-line size guard, and strict finite-number parsing.
#ifndef TDBN_CORE_MOCAP_TEXT_READER_H_
#define TDBN_CORE_MOCAP_TEXT_READER_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace tdbn::mocap {

inline constexpr size_t kMaxLineBytes = 1 << 20;
// Any value beyond this magnitude in a mocap file is treated as corrupt.
inline constexpr double kMaxMagnitude = 1e7;

class TextReader {
 public:
  TextReader(absl::string_view text, absl::string_view filename);

  // Advances to the next line (without its line ending). False at end of input, or on a line
  // longer than kMaxLineBytes, in which case status() is the error.
  bool Next(absl::string_view* line);
  const absl::Status& status() const { return status_; }
  int line_number() const { return line_number_; }
  bool at_end() const { return pos_ >= text_.size(); }

  absl::Status Error(absl::string_view message) const { return ErrorAt(line_number_, message); }
  absl::Status ErrorAt(int line, absl::string_view message) const;

 private:
  absl::string_view text_;
  std::string filename_;
  size_t pos_ = 0;
  int line_number_ = 0;
  absl::Status status_;
};

// `line` up to its first '#': in ASF and AMC files a '#' starts a comment anywhere on a line
// ("length 2  # thigh").
absl::string_view StripComment(absl::string_view line);

// Whitespace-separated tokens of `line`.
std::vector<absl::string_view> Tokens(absl::string_view line);
// Tokens into a caller-owned vector (cleared first), so hot loops do not allocate.
void TokensInto(absl::string_view line, std::vector<absl::string_view>* tokens);

// Parses the whole token as a finite decimal number with |value| <= kMaxMagnitude, optionally
// signed ('+' or '-', not both). One nearer to 0 than the smallest double (1e-400) reads as 0, as
// strtod would give it, since it is a value within the limit, not a corrupt one.
bool ParseNumber(absl::string_view token, double* value);
// Parses the whole token as an int in [lo, hi], optionally signed ('+' or '-', not both).
bool ParseInt(absl::string_view token, long lo, long hi, long* value);

}  // namespace tdbn::mocap

#endif  // TDBN_CORE_MOCAP_TEXT_READER_H_
