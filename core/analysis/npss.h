// Normalised Power Spectrum Similarity (Gopalakrishnan et al., CVPR 2019): how far the frequency
// content of generated motion is from real motion, per channel, weighted by the real channel's
// power. 0 = identical spectra; reported here in Hz so it does not depend on the window length.
#ifndef TDBN_CORE_ANALYSIS_NPSS_H_
#define TDBN_CORE_ANALYSIS_NPSS_H_

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace tdbn::analysis {

struct SpectrumOptions {
  int window = 128;   // frames per Welch segment (segments overlap by half, Hann-tapered)
  double fps = 40.0;  // frame rate, to express bins in Hz
};

// Welch power spectrum of each column of `frames` (frames x channels), mean removed per segment:
// (window/2 + 1) x channels, bin j at j * fps / window Hz. INVALID_ARGUMENT when there are fewer
// frames than one window, window < 4, or values are not finite.
absl::StatusOr<Eigen::MatrixXd> PowerSpectra(const Eigen::Ref<const Eigen::MatrixXd>& frames,
                                             const SpectrumOptions& options);

// NPSS = Σ_c w_c · EMD_c / Σ_c w_c, where EMD_c = Σ_j |F_real(j) - F_gen(j)| · Δf is the earth
// mover's distance between channel c's power spectra, each normalised to sum 1 (F = cumulative
// sum), and w_c the real channel's total power. Channels with no power in either signal are
// skipped. Both inputs need the same number of channels; their lengths may differ.
absl::StatusOr<double> Npss(const Eigen::Ref<const Eigen::MatrixXd>& real,
                            const Eigen::Ref<const Eigen::MatrixXd>& generated,
                            const SpectrumOptions& options);

}  // namespace tdbn::analysis

#endif  // TDBN_CORE_ANALYSIS_NPSS_H_
