#include "core/model/decoder.h"

#include <Eigen/Cholesky>

#include "absl/strings/str_cat.h"

namespace tdbn::model {

absl::StatusOr<LinearDecoder> FitLinearDecoder(const MatrixF& codes, const MatrixF& visible,
                                               double ridge) {
  const Eigen::Index hidden = codes.rows();
  const Eigen::Index frames = codes.cols();
  if (hidden < 1 || visible.rows() < 1) {
    return absl::InvalidArgumentError("decoder fit: no hidden or no visible units");
  }
  if (visible.cols() != frames || frames < 2) {
    return absl::InvalidArgumentError(absl::StrCat("decoder fit: ", frames, " code frames and ",
                                                   visible.cols(), " visible frames"));
  }
  if (!(ridge >= 0) || !codes.allFinite() || !visible.allFinite()) {
    return absl::InvalidArgumentError("decoder fit: non-finite data or negative ridge");
  }
  // Regress on [code; 1] so the bias is part of the same solve.
  Eigen::MatrixXd x(hidden + 1, frames);
  x.topRows(hidden) = codes.cast<double>();
  x.row(hidden).setOnes();
  Eigen::MatrixXd gram = x * x.transpose();
  gram.diagonal().head(hidden).array() += ridge * static_cast<double>(frames);
  const Eigen::MatrixXd cross = x * visible.cast<double>().transpose();  // (hidden+1) x visible
  const Eigen::LDLT<Eigen::MatrixXd> solver(gram);
  if (solver.info() != Eigen::Success || !solver.isPositive()) {
    return absl::FailedPreconditionError("decoder fit: the codes' Gram matrix is singular");
  }
  const Eigen::MatrixXd solution = solver.solve(cross);
  if (!solution.allFinite()) {
    return absl::FailedPreconditionError("decoder fit: the solution is not finite");
  }
  LinearDecoder decoder;
  decoder.w = solution.topRows(hidden).transpose().cast<float>();
  decoder.b = solution.row(hidden).transpose().cast<float>();
  return decoder;
}

}  // namespace tdbn::model
