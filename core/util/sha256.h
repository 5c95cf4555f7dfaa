// SHA-256 (FIPS 180-4), for model-file provenance (hashes of the training data) and checksums.
#ifndef TDBN_CORE_UTIL_SHA256_H_
#define TDBN_CORE_UTIL_SHA256_H_

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace tdbn::util {

class Sha256 {
 public:
  Sha256();
  void Update(std::string_view data);
  std::array<uint8_t, 32> Finish();  // the object is spent afterwards

 private:
  void Block(const uint8_t* p);
  std::array<uint32_t, 8> h_;
  std::array<uint8_t, 64> buf_{};
  size_t buf_len_ = 0;
  uint64_t total_ = 0;
};

std::array<uint8_t, 32> Sha256Digest(std::string_view data);
std::string Sha256Hex(std::string_view data);

}  // namespace tdbn::util

#endif  // TDBN_CORE_UTIL_SHA256_H_
