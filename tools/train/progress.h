// Training progress for a terminal: a one-line bar redrawn with '\r' on a TTY, plain lines every
// ~10% of each layer otherwise (logs, CI).
#ifndef TDBN_TOOLS_TRAIN_PROGRESS_H_
#define TDBN_TOOLS_TRAIN_PROGRESS_H_

#include <chrono>
#include <cstdio>
#include <string>

#include "core/model/tdbn.h"

namespace tdbn::train {

class ProgressPrinter {
 public:
  ProgressPrinter(std::FILE* out, bool interactive);
  void Report(const model::TrainingProgress& progress);
  // Ends a redrawn line so that what follows starts on its own line.
  void Finish();

 private:
  std::FILE* out_;
  bool interactive_;
  bool line_open_ = false;
  std::string stage_;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point stage_start_ = start_;
  std::chrono::steady_clock::time_point last_draw_{};
};

// "1:05" / "1:02:03".
std::string FormatDuration(double seconds);

}  // namespace tdbn::train

#endif  // TDBN_TOOLS_TRAIN_PROGRESS_H_
