#include "core/analysis/classifier.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace tdbn::analysis {

absl::StatusOr<NearestCentroid> NearestCentroid::Fit(const Eigen::Ref<const Eigen::MatrixXd>& rows,
                                                     const std::vector<int>& labels,
                                                     int num_classes) {
  if (num_classes < 1 || static_cast<Eigen::Index>(labels.size()) != rows.rows()) {
    return absl::InvalidArgumentError(absl::StrCat("NearestCentroid: ", rows.rows(), " rows, ",
                                                   labels.size(), " labels, ", num_classes,
                                                   " classes"));
  }
  if (!rows.allFinite()) return absl::InvalidArgumentError("NearestCentroid: non-finite feature");
  NearestCentroid c;
  c.centroids_ = Eigen::MatrixXd::Zero(num_classes, rows.cols());
  Eigen::VectorXi counts = Eigen::VectorXi::Zero(num_classes);
  for (size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < 0 || labels[i] >= num_classes) {
      return absl::InvalidArgumentError(
          absl::StrCat("NearestCentroid: label ", labels[i], " of row ", i, " out of range"));
    }
    c.centroids_.row(labels[i]) += rows.row(i);
    ++counts(labels[i]);
  }
  for (int k = 0; k < num_classes; ++k) {
    if (counts(k) == 0) {
      return absl::InvalidArgumentError(absl::StrCat("NearestCentroid: class ", k, " is empty"));
    }
    c.centroids_.row(k) /= counts(k);
  }
  Eigen::VectorXd var = Eigen::VectorXd::Zero(rows.cols());
  for (size_t i = 0; i < labels.size(); ++i) {
    var += (rows.row(i) - c.centroids_.row(labels[i])).transpose().array().square().matrix();
  }
  var /= std::max<double>(1, static_cast<double>(labels.size()) - num_classes);
  const double floor = 1e-6 + 1e-3 * var.maxCoeff();
  c.inverse_scale_ = (var.array().max(floor * floor).sqrt()).inverse().matrix();
  return c;
}

Eigen::VectorXd NearestCentroid::Distances(const Eigen::Ref<const Eigen::VectorXd>& sample) const {
  Eigen::VectorXd d(centroids_.rows());
  for (Eigen::Index k = 0; k < centroids_.rows(); ++k) {
    d(k) = ((sample - centroids_.row(k).transpose()).cwiseProduct(inverse_scale_)).norm();
  }
  return d;
}

int NearestCentroid::Classify(const Eigen::Ref<const Eigen::VectorXd>& sample) const {
  Eigen::Index best = 0;
  Distances(sample).minCoeff(&best);
  return static_cast<int>(best);
}

double NearestCentroid::Accuracy(const Eigen::Ref<const Eigen::MatrixXd>& rows,
                                 const std::vector<int>& labels) const {
  if (rows.rows() == 0) return 0;
  int correct = 0;
  for (Eigen::Index i = 0; i < rows.rows(); ++i) {
    correct += Classify(rows.row(i).transpose()) == labels[i];
  }
  return static_cast<double>(correct) / static_cast<double>(rows.rows());
}

}  // namespace tdbn::analysis
