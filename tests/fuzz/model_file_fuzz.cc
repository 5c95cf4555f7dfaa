// libFuzzer: ParseModelFile on arbitrary bytes. The checksum would stop nearly every mutation at
// the header, so the input is treated as the payload and wrapped in a valid header half the time.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/io/model_file.h"
#include "core/util/sha256.h"
#include "tests/fuzz/fuzz_util.h"

namespace {
void PutLe(uint64_t v, int bytes, std::string* out) {
  for (int i = 0; i < bytes; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string_view rest(reinterpret_cast<const char*>(data) + 1, size - 1);
  std::string bytes;
  if (data[0] & 1) {
    bytes.assign(tdbn::io::kModelFileMagic);
    PutLe(tdbn::io::kModelFormatVersion, 4, &bytes);
    PutLe(rest.size(), 8, &bytes);
    const auto digest = tdbn::util::Sha256Digest(rest);
    bytes.append(reinterpret_cast<const char*>(digest.data()), digest.size());
    bytes.append(rest);
  } else {
    bytes.assign(rest);
  }
  auto model = tdbn::io::ParseModelFile(bytes);
  tdbn::fuzz::CheckRejection(model.status());
  if (model.ok()) {
    // Whatever loads must be a model the writer accepts again.
    auto serialized = tdbn::io::SerializeModelFile(*model);
    if (!serialized.ok()) tdbn::fuzz::Die("loaded model does not serialize", serialized.status());
  }
  return 0;
}
