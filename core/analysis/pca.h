// Principal component analysis: fit on rows of samples (e.g. training codes or frames) and project
// other samples onto the leading components, for the 2-D/3-D pictures and distances of the paper.
#ifndef TDBN_CORE_ANALYSIS_PCA_H_
#define TDBN_CORE_ANALYSIS_PCA_H_

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace tdbn::analysis {

struct Pca {
  Eigen::VectorXd mean;        // dims
  Eigen::MatrixXd components;  // dims x k, orthonormal columns, by decreasing variance
  Eigen::VectorXd variance;    // k: variance of the samples along each component

  int dims() const { return static_cast<int>(mean.size()); }
  int num_components() const { return static_cast<int>(components.cols()); }
  // rows: n x dims -> n x k.
  Eigen::MatrixXd Project(const Eigen::Ref<const Eigen::MatrixXd>& rows) const;
};

// Fits `k` components to `rows` (n samples x dims). Each component's sign is fixed so that its
// largest-magnitude entry is positive, making results reproducible. INVALID_ARGUMENT when n < 2,
// k < 1, k > dims, or any value is not finite.
absl::StatusOr<Pca> FitPca(const Eigen::Ref<const Eigen::MatrixXd>& rows, int k);

}  // namespace tdbn::analysis

#endif  // TDBN_CORE_ANALYSIS_PCA_H_
