#include "client/stats.h"

#include <algorithm>
#include <cmath>

namespace tdbn::client {

void Samples::Add(double value) {
  if (!values_.empty() && value < values_.back()) sorted_ = false;
  values_.push_back(value);
  sum_ += value;
}

void Samples::Merge(const Samples& other) {
  if (other.values_.empty()) return;
  if (!values_.empty())
    sorted_ = false;
  else
    sorted_ = other.sorted_;
  values_.insert(values_.end(), other.values_.begin(), other.values_.end());
  sum_ += other.sum_;
}

double Samples::mean() const { return values_.empty() ? 0 : sum_ / values_.size(); }

double Samples::min() const {
  if (values_.empty()) return 0;
  return sorted_ ? values_.front() : *std::min_element(values_.begin(), values_.end());
}

double Samples::max() const {
  if (values_.empty()) return 0;
  return sorted_ ? values_.back() : *std::max_element(values_.begin(), values_.end());
}

double Samples::Percentile(double p) const {
  if (values_.empty()) return 0;
  if (!sorted_) {
    std::sort(values_.begin(), values_.end());
    sorted_ = true;
  }
  p = std::clamp(std::isnan(p) ? 0.0 : p, 0.0, 100.0);
  const double rank = p / 100.0 * static_cast<double>(values_.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(rank));
  const size_t hi = std::min(lo + 1, values_.size() - 1);
  const double frac = rank - static_cast<double>(lo);
  return values_[lo] + (values_[hi] - values_[lo]) * frac;
}

}  // namespace tdbn::client
