// The matrix kernels the generator steps with. Each output column is computed by the same
// instruction sequence whatever the number of columns, so one stream stepped alone and the same
// stream stepped inside a batch get bit-identical results (Eigen's GEMV and GEMM sum in
// different orders; mixing them would not).
#ifndef TDBN_CORE_MODEL_KERNEL_H_
#define TDBN_CORE_MODEL_KERNEL_H_

namespace tdbn::model {

// A column-major matrix view: element (r, c) at data[r + c * stride].
struct ConstView {
  const float* data;
  int rows;
  int cols;
  int stride;
};

// out[:, j] += Σ_k a[:, k] * x[k, j] for j < n, k ascending (x: a.cols x n, column stride ldx;
// out: a.rows x n, column stride ldo).
void AddProducts(ConstView a, const float* x, int ldx, int n, float* out, int ldo);

// AddProducts over the listed columns of a only (`columns` ascending, each < a.cols), in the same
// order. A skipped column whose x entries are all zero adds exactly nothing (o + w * 0 == o), so
// listing the columns with a non-zero entry gives AddProducts' result for less work.
void AddProductsOfColumns(ConstView a, const int* columns, int num_columns, const float* x, int ldx,
                          int n, float* out, int ldo);

// out[i, j] += Σ_r a[r, i] * x[r, j] (aᵀ x) for j < n, with 8 interleaved partial sums over r
// combined in a fixed order.
void AddTransposedProducts(ConstView a, const float* x, int ldx, int n, float* out, int ldo);

// x[i] = 1 / (1 + e^-x[i]) for i < n, in float arithmetic of our own (no libm): within a few
// ulp of the exact value, vectorised, and the same bits on every CPU. |x| is capped at 87 (the
// result is then within 2e-38 of 0 or 1); a NaN gives 1 (it reads as 87).
void SigmoidsInPlace(float* x, int n);

}  // namespace tdbn::model

#endif  // TDBN_CORE_MODEL_KERNEL_H_
