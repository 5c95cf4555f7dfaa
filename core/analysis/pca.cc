#include "core/analysis/pca.h"

#include <Eigen/Eigenvalues>
#include <algorithm>

#include "absl/strings/str_cat.h"

namespace tdbn::analysis {

Eigen::MatrixXd Pca::Project(const Eigen::Ref<const Eigen::MatrixXd>& rows) const {
  return (rows.rowwise() - mean.transpose()) * components;
}

absl::StatusOr<Pca> FitPca(const Eigen::Ref<const Eigen::MatrixXd>& rows, int k) {
  const Eigen::Index n = rows.rows(), dims = rows.cols();
  if (n < 2) return absl::InvalidArgumentError(absl::StrCat("PCA needs >= 2 samples, got ", n));
  if (k < 1 || k > dims) {
    return absl::InvalidArgumentError(
        absl::StrCat("PCA: asked for ", k, " components of ", dims, "-dimensional data"));
  }
  if (!rows.allFinite()) return absl::InvalidArgumentError("PCA: samples contain NaN or infinity");
  Pca pca;
  pca.mean = rows.colwise().mean().transpose();
  const Eigen::MatrixXd centered = rows.rowwise() - pca.mean.transpose();
  const Eigen::MatrixXd covariance = centered.transpose() * centered / static_cast<double>(n - 1);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(covariance);
  if (solver.info() != Eigen::Success) return absl::InternalError("PCA: eigen solver failed");
  // Eigenvalues come in increasing order.
  pca.components.resize(dims, k);
  pca.variance.resize(k);
  for (int i = 0; i < k; ++i) {
    const Eigen::Index col = dims - 1 - i;
    Eigen::VectorXd v = solver.eigenvectors().col(col);
    Eigen::Index largest = 0;
    v.cwiseAbs().maxCoeff(&largest);
    if (v(largest) < 0) v = -v;
    pca.components.col(i) = v;
    pca.variance(i) = std::max(0.0, solver.eigenvalues()(col));
  }
  return pca;
}

}  // namespace tdbn::analysis
