#include "core/model/kernel.h"

#include <algorithm>
#include <bit>
#include <cstdint>

namespace tdbn::model {
namespace {

// GCC builds the kernels for several x86-64 vector widths and the loader picks the widest the CPU
// has (ifunc): the release build targets baseline x86-64 (SSE2) so that the binary and the image
// run anywhere, and these two functions are most of a frame's cost. Floating-point contraction is
// off for this file (CMake), so every clone does the same roundings in the same order and a seed
// gives the same frames on every CPU.
// Not under the sanitizers: the loader runs the clone resolver before their runtime is set up
// (ThreadSanitizer crashes there), and they test the same source in its baseline build.
#if defined(__x86_64__) && defined(__ELF__) && !defined(__SANITIZE_THREAD__) && \
    !defined(__SANITIZE_ADDRESS__)
#define TDBN_KERNEL_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define TDBN_KERNEL_CLONES
#endif

constexpr int kColumnBlock = 8;  // output columns sharing one pass over a's columns

// o += a0*x0 + a1*x1 + a2*x2 + a3*x3, evaluated left to right (no reassociation), vectorised over
// rows.
inline void Axpy4(int rows, const float* __restrict a0, const float* __restrict a1,
                  const float* __restrict a2, const float* __restrict a3, float x0, float x1,
                  float x2, float x3, float* __restrict o) {
  for (int r = 0; r < rows; ++r) o[r] = o[r] + a0[r] * x0 + a1[r] * x1 + a2[r] * x2 + a3[r] * x3;
}

// Two output columns sharing the loads of a: each column's arithmetic is exactly Axpy4's.
inline void Axpy4x2(int rows, const float* __restrict a0, const float* __restrict a1,
                    const float* __restrict a2, const float* __restrict a3, const float* x,
                    const float* y, float* __restrict o, float* __restrict p) {
  const float x0 = x[0], x1 = x[1], x2 = x[2], x3 = x[3];
  const float y0 = y[0], y1 = y[1], y2 = y[2], y3 = y[3];
  for (int r = 0; r < rows; ++r) {
    o[r] = o[r] + a0[r] * x0 + a1[r] * x1 + a2[r] * x2 + a3[r] * x3;
    p[r] = p[r] + a0[r] * y0 + a1[r] * y1 + a2[r] * y2 + a3[r] * y3;
  }
}

// Four output columns sharing the loads of a (batches): each column's arithmetic is Axpy4's.
inline void Axpy4x4(int rows, const float* __restrict a0, const float* __restrict a1,
                    const float* __restrict a2, const float* __restrict a3, const float* x,
                    const float* y, const float* z, const float* w, float* __restrict o,
                    float* __restrict p, float* __restrict q, float* __restrict t) {
  const float x0 = x[0], x1 = x[1], x2 = x[2], x3 = x[3];
  const float y0 = y[0], y1 = y[1], y2 = y[2], y3 = y[3];
  const float z0 = z[0], z1 = z[1], z2 = z[2], z3 = z[3];
  const float w0 = w[0], w1 = w[1], w2 = w[2], w3 = w[3];
  for (int r = 0; r < rows; ++r) {
    o[r] = o[r] + a0[r] * x0 + a1[r] * x1 + a2[r] * x2 + a3[r] * x3;
    p[r] = p[r] + a0[r] * y0 + a1[r] * y1 + a2[r] * y2 + a3[r] * y3;
    q[r] = q[r] + a0[r] * z0 + a1[r] * z1 + a2[r] * z2 + a3[r] * z3;
    t[r] = t[r] + a0[r] * w0 + a1[r] * w1 + a2[r] * w2 + a3[r] * w3;
  }
}

inline void Axpy1(int rows, const float* __restrict a0, float x0, float* __restrict o) {
  for (int r = 0; r < rows; ++r) o[r] = o[r] + a0[r] * x0;
}

}  // namespace

TDBN_KERNEL_CLONES void AddProducts(ConstView a, const float* x, int ldx, int n, float* out,
                                    int ldo) {
  const int k4 = a.cols - a.cols % 4;
  for (int j0 = 0; j0 < n; j0 += kColumnBlock) {
    const int jn = std::min(kColumnBlock, n - j0);
    for (int k = 0; k < k4; k += 4) {
      const float* a0 = a.data + static_cast<long>(k) * a.stride;
      const float* a1 = a0 + a.stride;
      const float* a2 = a1 + a.stride;
      const float* a3 = a2 + a.stride;
      int j = j0;
      for (; j + 3 < j0 + jn; j += 4) {
        const float* xj = x + static_cast<long>(j) * ldx + k;
        float* oj = out + static_cast<long>(j) * ldo;
        Axpy4x4(a.rows, a0, a1, a2, a3, xj, xj + ldx, xj + 2L * ldx, xj + 3L * ldx, oj, oj + ldo,
                oj + 2L * ldo, oj + 3L * ldo);
      }
      for (; j + 1 < j0 + jn; j += 2) {
        Axpy4x2(a.rows, a0, a1, a2, a3, x + static_cast<long>(j) * ldx + k,
                x + static_cast<long>(j + 1) * ldx + k, out + static_cast<long>(j) * ldo,
                out + static_cast<long>(j + 1) * ldo);
      }
      if (j < j0 + jn) {
        const float* xj = x + static_cast<long>(j) * ldx + k;
        Axpy4(a.rows, a0, a1, a2, a3, xj[0], xj[1], xj[2], xj[3], out + static_cast<long>(j) * ldo);
      }
    }
    for (int k = k4; k < a.cols; ++k) {
      const float* a0 = a.data + static_cast<long>(k) * a.stride;
      for (int j = j0; j < j0 + jn; ++j) {
        Axpy1(a.rows, a0, x[static_cast<long>(j) * ldx + k], out + static_cast<long>(j) * ldo);
      }
    }
  }
}

TDBN_KERNEL_CLONES void AddProductsOfColumns(ConstView a, const int* columns, int num_columns,
                                             const float* x, int ldx, int n, float* out, int ldo) {
  const int c4 = num_columns - num_columns % 4;
  float gathered[kColumnBlock][4];  // x's values for the group's four columns, per output column
  for (int j0 = 0; j0 < n; j0 += kColumnBlock) {
    const int jn = std::min(kColumnBlock, n - j0);
    for (int c = 0; c < c4; c += 4) {
      const float* a0 = a.data + static_cast<long>(columns[c]) * a.stride;
      const float* a1 = a.data + static_cast<long>(columns[c + 1]) * a.stride;
      const float* a2 = a.data + static_cast<long>(columns[c + 2]) * a.stride;
      const float* a3 = a.data + static_cast<long>(columns[c + 3]) * a.stride;
      for (int j = 0; j < jn; ++j) {
        const float* xj = x + static_cast<long>(j0 + j) * ldx;
        for (int l = 0; l < 4; ++l) gathered[j][l] = xj[columns[c + l]];
      }
      int j = 0;
      for (; j + 3 < jn; j += 4) {
        float* oj = out + static_cast<long>(j0 + j) * ldo;
        Axpy4x4(a.rows, a0, a1, a2, a3, gathered[j], gathered[j + 1], gathered[j + 2],
                gathered[j + 3], oj, oj + ldo, oj + 2L * ldo, oj + 3L * ldo);
      }
      for (; j + 1 < jn; j += 2) {
        float* oj = out + static_cast<long>(j0 + j) * ldo;
        Axpy4x2(a.rows, a0, a1, a2, a3, gathered[j], gathered[j + 1], oj, oj + ldo);
      }
      if (j < jn) {
        const float* g = gathered[j];
        Axpy4(a.rows, a0, a1, a2, a3, g[0], g[1], g[2], g[3],
              out + static_cast<long>(j0 + j) * ldo);
      }
    }
    for (int c = c4; c < num_columns; ++c) {
      const float* a0 = a.data + static_cast<long>(columns[c]) * a.stride;
      for (int j = j0; j < j0 + jn; ++j) {
        Axpy1(a.rows, a0, x[static_cast<long>(j) * ldx + columns[c]],
              out + static_cast<long>(j) * ldo);
      }
    }
  }
}

namespace {

// Dot products of one column of a with `kColumns` columns of x, each summed as
// AddTransposedProducts defines (8 lanes over the first r8 rows, combined in a fixed order, then
// the tail in order): sharing each load of a between the columns is what makes the batch cheaper,
// not a new order.
template <int kColumns>
inline void TransposedDots(int rows, const float* ai, const float* const* xs, float* totals) {
  const int r8 = rows - rows % 8;
  float s[kColumns][8] = {};
  for (int r = 0; r < r8; r += 8) {
    for (int c = 0; c < kColumns; ++c) {
      for (int l = 0; l < 8; ++l) s[c][l] += ai[r + l] * xs[c][r + l];
    }
  }
  for (int c = 0; c < kColumns; ++c) {
    float total =
        ((s[c][0] + s[c][1]) + (s[c][2] + s[c][3])) + ((s[c][4] + s[c][5]) + (s[c][6] + s[c][7]));
    for (int r = r8; r < rows; ++r) total += ai[r] * xs[c][r];
    totals[c] = total;
  }
}

// Columns j .. j + kColumns - 1 of out += aᵀ x.
template <int kColumns>
inline void AddTransposedBlock(ConstView a, const float* x, int ldx, int j, float* out, int ldo) {
  const float* xs[kColumns];
  for (int c = 0; c < kColumns; ++c) xs[c] = x + static_cast<long>(j + c) * ldx;
  for (int i = 0; i < a.cols; ++i) {
    float totals[kColumns];
    TransposedDots<kColumns>(a.rows, a.data + static_cast<long>(i) * a.stride, xs, totals);
    for (int c = 0; c < kColumns; ++c) out[static_cast<long>(j + c) * ldo + i] += totals[c];
  }
}

}  // namespace

TDBN_KERNEL_CLONES void AddTransposedProducts(ConstView a, const float* x, int ldx, int n,
                                              float* out, int ldo) {
  int j = 0;
  for (; j + 7 < n; j += 8) AddTransposedBlock<8>(a, x, ldx, j, out, ldo);
  for (; j + 3 < n; j += 4) AddTransposedBlock<4>(a, x, ldx, j, out, ldo);
  for (; j < n; ++j) AddTransposedBlock<1>(a, x, ldx, j, out, ldo);
}

// e^t = 2^k e^r, k = round(t / ln 2), |r| <= ln 2 / 2, e^r by its Taylor polynomial to r^6
// (truncation < 2e-8), ln 2 split in two so that t - k ln 2 is exact enough; 2^k from its bits.
// Branch-free so that GCC vectorises it; libm's expf was a tenth of a batched step.
TDBN_KERNEL_CLONES void SigmoidsInPlace(float* x, int n) {
  constexpr float kRound = 12582912.0f;  // 1.5 * 2^23: adding it rounds to an integer
  for (int i = 0; i < n; ++i) {
    float t = -x[i];
    t = t > -87.0f ? t : -87.0f;  // also a NaN: t = -87, i.e. x read as 87
    t = t < 87.0f ? t : 87.0f;
    const float k = (t * 1.44269504f + kRound) - kRound;
    const float r = (t - k * 0.693145752f) - k * 1.42860677e-6f;
    const float p =
        1.0f +
        r * (1.0f +
             r * (0.5f + r * (0.166666672f +
                              r * (0.0416666679f + r * (0.00833333377f + r * 0.00138888892f)))));
    const float two_k = std::bit_cast<float>((static_cast<int32_t>(k) + 127) << 23);
    x[i] = 1.0f / (1.0f + p * two_k);
  }
}

}  // namespace tdbn::model
