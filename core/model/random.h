// A small, seedable, platform-independent random source for training and generation: the same
// seed gives the same numbers on every compiler and standard library (std::*_distribution don't).
#ifndef TDBN_CORE_MODEL_RANDOM_H_
#define TDBN_CORE_MODEL_RANDOM_H_

#include <cmath>
#include <cstdint>

namespace tdbn::model {

// xoshiro256** seeded through splitmix64. 40 bytes of state: cheap to copy into every stream.
class Rng {
 public:
  explicit Rng(uint64_t seed = 1) {
    for (uint64_t& word : s_) {
      seed += 0x9e3779b97f4a7c15ULL;
      uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      word = z ^ (z >> 31);
    }
  }

  uint64_t Next() {
    const uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }

  // Uniform in [0, 1) with 24 random bits: exact in float.
  float Uniform() { return static_cast<float>(Next() >> 40) * (1.0f / 16777216.0f); }

  // Uniform integer in [0, n), n > 0 (Lemire's multiply; the tiny bias is irrelevant here).
  uint64_t Below(uint64_t n) {
    return static_cast<uint64_t>((static_cast<unsigned __int128>(Next()) * n) >> 64);
  }

  // Standard normal by Box-Muller in double (one value per call, no cached spare: keeps the state
  // a pure function of the number of calls).
  float Normal() {
    const double u1 = (static_cast<double>(Next() >> 11) + 1.0) * (1.0 / 9007199254740992.0);
    const double u2 = static_cast<double>(Next() >> 11) * (1.0 / 9007199254740992.0);
    return static_cast<float>(std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2));
  }

  // Two independent standard normals from one Box-Muller transform (half the cost per value).
  void NormalPair(float* a, float* b) {
    // Float math: this runs 75 times per generated frame (the feedback noise).
    const float u1 = (static_cast<float>(Next() >> 40) + 1.0f) * (1.0f / 16777217.0f);
    const float u2 = static_cast<float>(Next() >> 40) * (1.0f / 16777216.0f);
    const float r = std::sqrt(-2.0f * std::log(u1));
    const float angle = 6.2831853f * u2;
    *a = r * std::cos(angle);
    *b = r * std::sin(angle);
  }

  friend bool operator==(const Rng&, const Rng&) = default;

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

}  // namespace tdbn::model

#endif  // TDBN_CORE_MODEL_RANDOM_H_
