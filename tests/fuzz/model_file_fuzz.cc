// libFuzzer: ParseModelFile on arbitrary bytes. The checksum would stop nearly every mutation at
// the header, so the input is treated as the payload and wrapped in a valid header half the time.
// Whatever loads is also served the way the server would: a generator from the model's own
// settings steps a few frames, with a perturbation.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "core/io/model_file.h"
#include "core/model/generator.h"
#include "core/util/sha256.h"
#include "tests/fuzz/fuzz_util.h"

namespace {
void PutLe(uint64_t v, int bytes, std::string* out) {
  for (int i = 0; i < bytes; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

// A loaded model may still be refused by the generator (no seed clip long enough, no controls),
// but only with an error; what it accepts must step.
void Generate(std::shared_ptr<const tdbn::model::Model> model, uint8_t choice) {
  namespace m = tdbn::model;
  const m::GeneratorOptions options = m::ModelGeneratorOptions(*model);
  auto generator = m::Generator::Create(model, options);
  tdbn::fuzz::CheckRejection(generator.status());
  if (!generator.ok()) return;
  auto control = m::ControlPattern(*model, m::Named(model->controls[0].name));
  tdbn::fuzz::CheckRejection(control.status());
  if (!control.ok()) return;
  m::Frame frame;
  for (int i = 0; i < 4; ++i) {
    if (i == 1) {
      const auto part = static_cast<tdbn::data::BodyPart>(choice % tdbn::data::kNumBodyParts);
      tdbn::fuzz::CheckRejection(generator->Perturb(part, (choice >> 3) % 4, 2));
    }
    const absl::Status status = generator->Step(*control, &frame);
    if (!status.ok()) tdbn::fuzz::Die("Generator::Step on a loaded model", status);
  }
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
    Generate(std::make_shared<const tdbn::model::Model>(*std::move(model)), data[0]);
  }
  return 0;
}
