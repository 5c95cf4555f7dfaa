// The generator's kernels against a plain scalar evaluation of the same sums in the documented
// order: equal to the bit (no reassociation, no fused multiply-add), so frames depend neither on
// how the compiler vectorised the kernel nor on the batch a stream is stepped in.
#include "core/model/kernel.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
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
      for (int n : {1, 3, 8, 13}) {  // 13: the 8- and 4-column blocks and a lone column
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

// The same formula one value at a time, where the compiler cannot vectorise: the kernel's clone
// (AVX-512 on the build machines) must give its bits.
float ScalarSigmoid(float x) {
  volatile float t = -x;  // volatile: keep this evaluation scalar and in the written order
  t = t > -87.0f ? t : -87.0f;
  t = t < 87.0f ? t : 87.0f;
  const float k = (t * 1.44269504f + 12582912.0f) - 12582912.0f;
  const float r = (t - k * 0.693145752f) - k * 1.42860677e-6f;
  const float p =
      1.0f +
      r * (1.0f + r * (0.5f + r * (0.166666672f + r * (0.0416666679f + r * (0.00833333377f +
                                                                            r * 0.00138888892f)))));
  const float two_k = std::bit_cast<float>((static_cast<int32_t>(k) + 127) << 23);
  return 1.0f / (1.0f + p * two_k);
}

TEST(KernelTest, SigmoidsAreWithinAFewUlpOfTheExactValueAndTheSameBitsAsScalar) {
  std::vector<float> x;
  for (float v = -100.0f; v <= 100.0f; v += 0.0137f) x.push_back(v);
  for (float v :
       {0.0f, -0.0f, 1e-30f, -1e-30f, 86.9f, -86.9f, 87.0f, -87.0f, 88.7f, -88.7f, 1e30f, -1e30f}) {
    x.push_back(v);
  }
  x.push_back(std::numeric_limits<float>::infinity());
  x.push_back(-std::numeric_limits<float>::infinity());
  std::vector<float> y = x;
  SigmoidsInPlace(y.data(), static_cast<int>(y.size()));
  double worst_ulp = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    ASSERT_EQ(std::bit_cast<uint32_t>(y[i]), std::bit_cast<uint32_t>(ScalarSigmoid(x[i])))
        << "x = " << x[i];
    const double exact = 1.0 / (1.0 + std::exp(-static_cast<double>(x[i])));
    ASSERT_TRUE(y[i] >= 0.0f && y[i] <= 1.0f) << x[i];
    if (std::abs(x[i]) < 80) {  // beyond, both round to 0 or 1 within 2e-38
      const double ulp =
          std::abs(std::nextafter(static_cast<float>(exact), 2.0f) - static_cast<float>(exact));
      worst_ulp = std::max(worst_ulp, std::abs(y[i] - exact) / std::max(ulp, 1e-45));
    } else {
      EXPECT_NEAR(y[i], exact, 2e-38) << x[i];
    }
  }
  EXPECT_LE(worst_ulp, 4.0);
  std::printf("worst error %.2f ulp over %zu values\n", worst_ulp, x.size());
  // NaN does not propagate (the model's inputs are finite; Validate checks the weights).
  float nan = std::numeric_limits<float>::quiet_NaN();
  SigmoidsInPlace(&nan, 1);
  EXPECT_TRUE(nan >= 0.0f && nan <= 1.0f);
}

}  // namespace
}  // namespace tdbn::model
