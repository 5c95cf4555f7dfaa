#include "core/io/model_file.h"

#include <array>
#include <cstring>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/data/layout.h"
#include "core/io/model_check.h"
#include "core/io/model_proto.h"
#include "core/util/file.h"
#include "core/util/sha256.h"
#include "google/protobuf/io/coded_stream.h"
#include "google/protobuf/io/zero_copy_stream_impl_lite.h"
#include "google/protobuf/wire_format_lite.h"
#include "tdbn/file/v1/model.pb.h"

namespace tdbn::io {
namespace {

constexpr size_t kVersionOffset = 8;
constexpr size_t kLengthOffset = 12;
constexpr size_t kDigestOffset = 20;

void PutLittleEndian(uint64_t value, int bytes, std::string* out) {
  for (int i = 0; i < bytes; ++i) out->push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

uint64_t GetLittleEndian(std::string_view bytes, size_t offset, int size) {
  uint64_t value = 0;
  for (int i = 0; i < size; ++i) {
    value |= uint64_t{static_cast<uint8_t>(bytes[offset + i])} << (8 * i);
  }
  return value;
}

using google::protobuf::Descriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::internal::WireFormatLite;

// A parse allocates per message, string, unknown field and varint element, at up to ~100 times
// their 2 bytes on the wire: a small file of empty messages could take gigabytes before any
// check ran. Packed floats (the weights, nearly all of a real model) cost what they weigh and
// are not counted. A model this library writes holds a few thousand counted elements.
constexpr int64_t kMaxPayloadElements = int64_t{1} << 20;

bool CountVarints(std::string_view bytes, int64_t* budget) {
  for (char c : bytes) {
    if ((static_cast<uint8_t>(c) & 0x80) == 0 && --*budget < 0) return false;
  }
  return true;
}

// Walks the wire format against the schema, counting what a parse would allocate one by one.
// Malformed input ends the walk without an error: ParseFromArray then says what is wrong.
bool WithinElementBudget(std::string_view payload, google::protobuf::io::CodedInputStream* in,
                         const Descriptor* type, int64_t* budget) {
  while (true) {
    const uint32_t tag = in->ReadTag();
    if (tag == 0) return true;
    const FieldDescriptor* field = type->FindFieldByNumber(static_cast<int>(tag >> 3));
    bool counted = field == nullptr || field->is_repeated();
    switch (WireFormatLite::GetTagWireType(tag)) {
      case WireFormatLite::WIRETYPE_VARINT: {
        uint64_t ignored;
        if (!in->ReadVarint64(&ignored)) return true;
        break;
      }
      case WireFormatLite::WIRETYPE_FIXED64:
        if (!in->Skip(8)) return true;
        break;
      case WireFormatLite::WIRETYPE_FIXED32:
        if (!in->Skip(4)) return true;
        break;
      case WireFormatLite::WIRETYPE_LENGTH_DELIMITED: {
        uint32_t length;
        if (!in->ReadVarint32(&length)) return true;
        const int position = in->CurrentPosition();
        if (length > payload.size() - static_cast<size_t>(position)) return true;
        if (field != nullptr && field->type() == FieldDescriptor::TYPE_MESSAGE) {
          if (--*budget < 0) return false;
          const auto limit = in->PushLimit(static_cast<int>(length));
          if (!WithinElementBudget(payload, in, field->message_type(), budget)) return false;
          in->PopLimit(limit);
          if (in->CurrentPosition() != position + static_cast<int>(length)) return true;
          continue;
        }
        if (field != nullptr && field->is_repeated() &&
            field->cpp_type() != field->CPPTYPE_STRING) {
          // Packed: floats are free, varints count one per element.
          counted = false;
          if (field->type() != FieldDescriptor::TYPE_FLOAT &&
              field->type() != FieldDescriptor::TYPE_DOUBLE &&
              !CountVarints(payload.substr(position, length), budget)) {
            return false;
          }
        } else {
          counted = true;  // a string, bytes, or an unknown field kept as bytes
        }
        if (!in->Skip(static_cast<int>(length))) return true;
        break;
      }
      default:
        return true;  // groups: not proto3; the parse decides
    }
    if (counted && --*budget < 0) return false;
  }
}

// Both the file-level checks (skeleton, layout) and the model's own (what generation relies on).
absl::Status CheckAll(const model::Model& model) {
  if (absl::Status s = CheckModel(model); !s.ok()) return s;
  if (absl::Status s = model.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("inconsistent model: ", s.message()));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::string> SerializeModelFile(const model::Model& model) {
  if (absl::Status s = CheckAll(model); !s.ok()) return s;
  tdbn::file::v1::Model proto;
  ModelToProto(model, &proto);
  // Deterministic (sorted maps) so that the same model always gives the same bytes and digest.
  std::string payload;
  {
    google::protobuf::io::StringOutputStream stream(&payload);
    google::protobuf::io::CodedOutputStream coded(&stream);
    coded.SetSerializationDeterministic(true);
    if (!proto.SerializeToCodedStream(&coded)) {
      return absl::InternalError("cannot serialize the model payload");
    }
  }
  if (static_cast<int64_t>(payload.size()) > kMaxModelFileBytes - kModelHeaderBytes) {
    return absl::InvalidArgumentError(absl::StrCat("model payload is ", payload.size(),
                                                   " bytes, over the limit of ",
                                                   kMaxModelFileBytes - kModelHeaderBytes));
  }
  // Never write what cannot be read back: proto3 strings must be UTF-8, for one.
  tdbn::file::v1::Model reread;
  if (!reread.ParseFromString(payload)) {
    return absl::InvalidArgumentError(
        "the model does not survive serialisation (a name that is not valid UTF-8?)");
  }
  std::string file;
  file.reserve(kModelHeaderBytes + payload.size());
  file.append(kModelFileMagic);
  PutLittleEndian(kModelFormatVersion, 4, &file);
  PutLittleEndian(payload.size(), 8, &file);
  const std::array<uint8_t, 32> digest = util::Sha256Digest(payload);
  file.append(reinterpret_cast<const char*>(digest.data()), digest.size());
  file.append(payload);
  return file;
}

absl::Status WriteModelFile(const model::Model& model, const std::string& path) {
  absl::StatusOr<std::string> bytes = SerializeModelFile(model);
  if (!bytes.ok()) {
    return absl::Status(bytes.status().code(),
                        absl::StrCat("cannot write ", path, ": ", bytes.status().message()));
  }
  return util::WriteFileAtomically(path, *bytes);
}

absl::StatusOr<model::Model> ParseModelFile(std::string_view bytes) {
  if (bytes.empty()) return absl::InvalidArgumentError("empty file: not a tdbn model file");
  const size_t magic_len = std::min(bytes.size(), kModelFileMagic.size());
  if (bytes.substr(0, magic_len) != kModelFileMagic.substr(0, magic_len)) {
    return absl::InvalidArgumentError("not a tdbn model file (unrecognised magic bytes)");
  }
  // A file cut inside the header still says which version wrote it, if it got that far.
  if (bytes.size() >= kLengthOffset) {
    const uint32_t version = static_cast<uint32_t>(GetLittleEndian(bytes, kVersionOffset, 4));
    if (version > kModelFormatVersion) {
      return absl::FailedPreconditionError(absl::StrCat("model format v", version,
                                                        " is newer than this build supports (v",
                                                        kModelFormatVersion, ")"));
    }
    if (version == 0) return absl::InvalidArgumentError("invalid model format version 0");
  }
  if (bytes.size() < static_cast<size_t>(kModelHeaderBytes)) {
    return absl::DataLossError(absl::StrCat("truncated tdbn model file: ", bytes.size(),
                                            " bytes, the header alone is ", kModelHeaderBytes));
  }
  const uint64_t length = GetLittleEndian(bytes, kLengthOffset, 8);
  if (length > static_cast<uint64_t>(kMaxModelFileBytes - kModelHeaderBytes)) {
    return absl::InvalidArgumentError(absl::StrCat("declared payload length ", length,
                                                   " bytes exceeds the limit of ",
                                                   kMaxModelFileBytes - kModelHeaderBytes));
  }
  const std::string_view payload = bytes.substr(kModelHeaderBytes);
  if (payload.size() < length) {
    return absl::DataLossError(absl::StrCat("truncated tdbn model file: header declares ", length,
                                            " payload bytes, file holds ", payload.size()));
  }
  if (payload.size() > length) {
    return absl::DataLossError(absl::StrCat("tdbn model file has ", payload.size() - length,
                                            " unexpected bytes after the payload"));
  }
  const std::array<uint8_t, 32> digest = util::Sha256Digest(payload);
  if (std::memcmp(digest.data(), bytes.data() + kDigestOffset, digest.size()) != 0) {
    return absl::DataLossError("checksum mismatch: the tdbn model file is corrupted");
  }
  {
    google::protobuf::io::CodedInputStream in(reinterpret_cast<const uint8_t*>(payload.data()),
                                              static_cast<int>(payload.size()));
    int64_t budget = kMaxPayloadElements;
    if (!WithinElementBudget(payload, &in, tdbn::file::v1::Model::descriptor(), &budget)) {
      return absl::InvalidArgumentError(
          absl::StrCat("model payload holds more than ", kMaxPayloadElements,
                       " messages, strings and integers: not a model file this library writes"));
    }
  }
  tdbn::file::v1::Model proto;
  if (!proto.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
    return absl::DataLossError("model payload does not parse as tdbn.file.v1.Model");
  }
  absl::StatusOr<model::Model> model = ModelFromProto(proto);
  if (!model.ok()) return model.status();
  if (absl::Status s = CheckAll(*model); !s.ok()) return s;
  data::CacheChannelIndex(model->skeleton, &model->layout);
  return model;
}

absl::StatusOr<model::Model> ReadModelFile(const std::string& path) {
  absl::StatusOr<std::string> bytes = util::ReadFile(path, kMaxModelFileBytes);
  if (!bytes.ok()) return bytes.status();
  absl::StatusOr<model::Model> model = ParseModelFile(*bytes);
  if (!model.ok()) {
    return absl::Status(model.status().code(), absl::StrCat(path, ": ", model.status().message()));
  }
  return model;
}

}  // namespace tdbn::io
