// Elementwise helpers shared by the RBM, CRBM and generator code (internal to tdbn_model).
#ifndef TDBN_CORE_MODEL_MATH_H_
#define TDBN_CORE_MODEL_MATH_H_

#include <cmath>
#include <utility>
#include <vector>

#include "core/model/model.h"
#include "core/model/random.h"

namespace tdbn::model {

inline float Sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

// log(1 + e^x) without overflow.
inline double Softplus(double x) {
  return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x));
}

inline void SigmoidInPlace(MatrixF* m) {
  float* p = m->data();
  for (Eigen::Index i = 0; i < m->size(); ++i) p[i] = Sigmoid(p[i]);
}

// Replaces each probability by a 0/1 sample.
inline void SampleBernoulliInPlace(MatrixF* m, Rng* rng) {
  float* p = m->data();
  for (Eigen::Index i = 0; i < m->size(); ++i) p[i] = rng->Uniform() < p[i] ? 1.0f : 0.0f;
}

// Fisher-Yates with our own RNG, so the order does not depend on the standard library.
inline void Shuffle(std::vector<int>* v, Rng* rng) {
  for (size_t i = v->size(); i > 1; --i) std::swap((*v)[i - 1], (*v)[rng->Below(i)]);
}

}  // namespace tdbn::model

#endif  // TDBN_CORE_MODEL_MATH_H_
