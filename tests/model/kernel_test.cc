// The generator's kernels against a plain scalar evaluation of the same sums in the documented
// order: equal to the bit (no reassociation, no fused multiply-add), so frames depend neither on
// how the compiler vectorised the kernel nor on the batch a stream is stepped in.
#include "core/model/kernel.h"

#include <cstring>
#include <vector>

#include "core/model/random.h"
#include "gtest/gtest.h"

namespace tdbn::model {
namespace {

std::vector<float> RandomValues(int n, Rng* rng) {
  std::vector<float> v(n);
  for (float& x : v) x = 2 * rng->Uniform() - 1;
  return v;
}

bool BitEqual(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// Odd shapes reach every tail: rows not a multiple of the vector width, columns not a multiple of
// 4, batches of 1, 2, 3, 4, 7, 8, 9 and 19 columns.
TEST(KernelTest, AddProductsEqualsScalarSumsInColumnOrder) {
  Rng rng(5);
  for (int rows : {1, 7, 30, 150}) {
    for (int cols : {1, 3, 4, 33, 450}) {
      for (int n : {1, 2, 3, 4, 7, 8, 9, 19}) {
        const int stride = rows + 3, ldx = cols + 1, ldo = rows + 2;
        const std::vector<float> a = RandomValues(stride * cols, &rng);
        const std::vector<float> x = RandomValues(ldx * n, &rng);
        const std::vector<float> start = RandomValues(ldo * n, &rng);
        std::vector<float> out = start, expected = start;
        AddProducts({a.data(), rows, cols, stride}, x.data(), ldx, n, out.data(), ldo);
        // The kernel's order: columns of a in groups of four, each group added left to right.
        const int k4 = cols - cols % 4;
        for (int j = 0; j < n; ++j) {
          for (int r = 0; r < rows; ++r) {
            float o = expected[r + j * ldo];
            for (int k = 0; k < k4; k += 4) {
              volatile float t = o + a[r + k * stride] * x[k + j * ldx];
              t = t + a[r + (k + 1) * stride] * x[k + 1 + j * ldx];
              t = t + a[r + (k + 2) * stride] * x[k + 2 + j * ldx];
              t = t + a[r + (k + 3) * stride] * x[k + 3 + j * ldx];
              o = t;
            }
            for (int k = k4; k < cols; ++k) {
              volatile float t = o + a[r + k * stride] * x[k + j * ldx];
              o = t;
            }
            expected[r + j * ldo] = o;
          }
        }
        ASSERT_TRUE(BitEqual(out, expected)) << rows << "x" << cols << ", n " << n;
      }
    }
  }
}

// Listing only the columns whose x entries are not all zero gives AddProducts' bits; listing all
// columns is AddProducts.
TEST(KernelTest, AddProductsOfColumnsSkipsZeroColumnsWithoutChangingABit) {
  Rng rng(7);
  for (int rows : {1, 7, 150}) {
    for (int cols : {1, 5, 90}) {
      for (int n : {1, 2, 3, 4, 7, 8, 9, 19}) {
        const int stride = rows + 3, ldx = cols + 1, ldo = rows + 2;
        const std::vector<float> a = RandomValues(stride * cols, &rng);
        std::vector<float> x = RandomValues(ldx * n, &rng);
        std::vector<int> all, nonzero;
        for (int k = 0; k < cols; ++k) {
          all.push_back(k);
          if (rng.Uniform() < 0.6f) {  // a column of zeros in every output column
            for (int j = 0; j < n; ++j) x[k + j * ldx] = 0;
          } else {
            nonzero.push_back(k);
            if (n > 1) x[k + (n - 1) * ldx] = 0;  // zero in some outputs only: still listed
          }
        }
        const std::vector<float> start = RandomValues(ldo * n, &rng);
        std::vector<float> expected = start, listed_all = start, listed_nonzero = start;
        AddProducts({a.data(), rows, cols, stride}, x.data(), ldx, n, expected.data(), ldo);
        AddProductsOfColumns({a.data(), rows, cols, stride}, all.data(), cols, x.data(), ldx, n,
                             listed_all.data(), ldo);
        AddProductsOfColumns({a.data(), rows, cols, stride}, nonzero.data(),
                             static_cast<int>(nonzero.size()), x.data(), ldx, n,
                             listed_nonzero.data(), ldo);
        ASSERT_TRUE(BitEqual(listed_all, expected)) << rows << "x" << cols << ", n " << n;
        ASSERT_TRUE(BitEqual(listed_nonzero, expected))
            << rows << "x" << cols << ", n " << n << ", " << nonzero.size() << " listed";
        if (!nonzero.empty()) {
          ASSERT_FALSE(BitEqual(listed_nonzero, start));
        }
      }
    }
  }
}

TEST(KernelTest, AddTransposedProductsEqualsEightLaneScalarSums) {
  Rng rng(6);
  for (int rows : {1, 8, 13, 150}) {
    for (int cols : {1, 5, 90}) {
      for (int n : {1, 3, 8}) {
        const int stride = rows + 1, ldx = rows + 2, ldo = cols + 3;
        const std::vector<float> a = RandomValues(stride * cols, &rng);
        const std::vector<float> x = RandomValues(ldx * n, &rng);
        const std::vector<float> start = RandomValues(ldo * n, &rng);
        std::vector<float> out = start, expected = start;
        AddTransposedProducts({a.data(), rows, cols, stride}, x.data(), ldx, n, out.data(), ldo);
        const int r8 = rows - rows % 8;
        for (int j = 0; j < n; ++j) {
          for (int i = 0; i < cols; ++i) {
            volatile float s[8] = {0, 0, 0, 0, 0, 0, 0, 0};
            for (int r = 0; r < r8; ++r) s[r % 8] = s[r % 8] + a[r + i * stride] * x[r + j * ldx];
            volatile float total =
                ((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7]));
            for (int r = r8; r < rows; ++r) total = total + a[r + i * stride] * x[r + j * ldx];
            expected[i + j * ldo] = expected[i + j * ldo] + total;
          }
        }
        ASSERT_TRUE(BitEqual(out, expected)) << rows << "x" << cols << ", n " << n;
      }
    }
  }
}

}  // namespace
}  // namespace tdbn::model
