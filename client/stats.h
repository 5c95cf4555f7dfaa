// Distribution summaries for measured quantities (frame lateness, inter-arrival times): count,
// mean, min/max and percentiles over the exact samples.
#ifndef TDBN_CLIENT_STATS_H_
#define TDBN_CLIENT_STATS_H_

#include <cstddef>
#include <cstdint>
#include <vector>

namespace tdbn::client {

// Keeps every sample (8 bytes each; 2000 streams x 40 fps x 60 s is ~38 MB) so percentiles are
// exact, not bucketed. Not thread-safe: keep one per thread or stream and Merge.
class Samples {
 public:
  void Add(double value);
  void Merge(const Samples& other);
  void Reserve(int64_t n) { values_.reserve(static_cast<size_t>(n)); }

  int64_t count() const { return static_cast<int64_t>(values_.size()); }
  double mean() const;  // 0 when empty
  double min() const;   // 0 when empty
  double max() const;   // 0 when empty
  // p in [0, 100], linear interpolation between closest ranks (p0 = min, p100 = max); 0 when
  // empty. Sorts lazily: O(n log n) once after the last Add.
  double Percentile(double p) const;

 private:
  mutable std::vector<double> values_;
  mutable bool sorted_ = true;
  double sum_ = 0;
};

}  // namespace tdbn::client

#endif  // TDBN_CLIENT_STATS_H_
