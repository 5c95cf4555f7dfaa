// Fits a part's linear decoder: the least-squares readout of real frames from their codes, an
// alternative to the RBM's own (tied) mean that does not shrink the range of motion.
#ifndef TDBN_CORE_MODEL_DECODER_H_
#define TDBN_CORE_MODEL_DECODER_H_

#include "absl/status/statusor.h"
#include "core/model/model.h"

namespace tdbn::model {

// Minimises Σ_t |visible_t − (w code_t + b)|² + ridge · frames · |w|² over w and b (the bias is not
// penalised), with `codes` hidden x frames and `visible` features x frames. Solved in double
// precision through the normal equations; a small ridge keeps unused or duplicate units from
// making them singular.
absl::StatusOr<LinearDecoder> FitLinearDecoder(const MatrixF& codes, const MatrixF& visible,
                                               double ridge = 1e-4);

}  // namespace tdbn::model

#endif  // TDBN_CORE_MODEL_DECODER_H_
