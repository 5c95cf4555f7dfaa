#include "tools/train/progress.h"

#include <cmath>

#include "absl/strings/str_format.h"

namespace tdbn::train {

std::string FormatDuration(double seconds) {
  const long s = std::lround(std::max(0.0, seconds));
  if (s >= 3600) return absl::StrFormat("%d:%02d:%02d", s / 3600, (s / 60) % 60, s % 60);
  return absl::StrFormat("%d:%02d", s / 60, s % 60);
}

ProgressPrinter::ProgressPrinter(std::FILE* out, bool interactive)
    : out_(out), interactive_(interactive) {}

void ProgressPrinter::Report(const model::TrainingProgress& p) {
  const auto now = std::chrono::steady_clock::now();
  if (p.stage != stage_) {
    stage_ = p.stage;
    stage_start_ = now;
    last_decile_ = -1;
  }
  const int epoch = p.epoch.epoch;
  const int epochs = std::max(1, p.epoch.epochs);
  const double stage_elapsed = std::chrono::duration<double>(now - stage_start_).count();
  const double eta = epoch > 0 ? stage_elapsed / epoch * (epochs - epoch) : 0;
  const double total = std::chrono::duration<double>(now - start_).count();
  if (interactive_) {
    // Redraw at most ~20 times a second, and always on a layer's last epoch.
    if (epoch != epochs && now - last_draw_ < std::chrono::milliseconds(50)) return;
    last_draw_ = now;
    constexpr int kWidth = 24;
    const int filled = epoch * kWidth / epochs;
    const std::string bar = std::string(filled, '#') + std::string(kWidth - filled, '.');
    absl::FPrintF(out_,
                  "\r[%d/%d %-9s] %s epoch %4d/%-4d err %.4f  layer ETA %s  elapsed %s \x1b[K",
                  p.stage_index + 1, p.num_stages, p.stage, bar, epoch, epochs,
                  p.epoch.reconstruction_error, FormatDuration(eta), FormatDuration(total));
    line_open_ = true;
    if (epoch == epochs) {
      std::fputc('\n', out_);
      line_open_ = false;
    }
  } else {
    const int decile = epoch * 10 / epochs;
    if (decile == last_decile_ && epoch != 1) return;
    last_decile_ = decile;
    absl::FPrintF(out_,
                  "layer %d/%d %s: epoch %d/%d reconstruction error %.4f (ETA %s, %s elapsed)\n",
                  p.stage_index + 1, p.num_stages, p.stage, epoch, epochs,
                  p.epoch.reconstruction_error, FormatDuration(eta), FormatDuration(total));
  }
  std::fflush(out_);
}

void ProgressPrinter::Finish() {
  if (line_open_) std::fputc('\n', out_);
  line_open_ = false;
  std::fflush(out_);
}

}  // namespace tdbn::train
