// A nearest-centroid classifier on standardised feature vectors: which training motion (walk, run,
// bend) a window of generated motion looks most like. Deliberately simple so its verdicts are easy
// to trust and explain.
#ifndef TDBN_CORE_ANALYSIS_CLASSIFIER_H_
#define TDBN_CORE_ANALYSIS_CLASSIFIER_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace tdbn::analysis {

class NearestCentroid {
 public:
  // rows: n samples x dims; labels[i] in [0, num_classes). Features are scaled by the pooled
  // within-class standard deviation (floored) so no single feature dominates. Every class needs at
  // least one sample.
  static absl::StatusOr<NearestCentroid> Fit(const Eigen::Ref<const Eigen::MatrixXd>& rows,
                                             const std::vector<int>& labels, int num_classes);

  int Classify(const Eigen::Ref<const Eigen::VectorXd>& sample) const;
  // Scaled distance of `sample` to each centroid.
  Eigen::VectorXd Distances(const Eigen::Ref<const Eigen::VectorXd>& sample) const;
  // Fraction of rows classified as their label (training accuracy when given the training set).
  double Accuracy(const Eigen::Ref<const Eigen::MatrixXd>& rows,
                  const std::vector<int>& labels) const;

  const Eigen::MatrixXd& centroids() const { return centroids_; }  // classes x dims (unscaled)

 private:
  Eigen::MatrixXd centroids_;
  Eigen::VectorXd inverse_scale_;
};

}  // namespace tdbn::analysis

#endif  // TDBN_CORE_ANALYSIS_CLASSIFIER_H_
