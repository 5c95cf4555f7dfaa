// libFuzzer: ParseAsf on arbitrary text must return a Skeleton or an error, never crash or hang.
#include <cstddef>
#include <cstdint>

#include "absl/strings/string_view.h"
#include "core/mocap/asf.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const absl::string_view text(reinterpret_cast<const char*>(data), size);
  auto skeleton = tdbn::mocap::ParseAsf(text, "fuzz.asf");
  tdbn::fuzz::CheckRejection(skeleton.status());
  return 0;
}
