// The .tdbn model file: a versioned, checksummed container around the protobuf payload
// (tdbn.file.v1.Model). Layout, all integers little-endian:
//   offset 0   8 bytes   magic "TDBNMDL\0"
//   offset 8   uint32    format version (kModelFormatVersion)
//   offset 12  uint64    payload length in bytes
//   offset 20  32 bytes  SHA-256 of the payload
//   offset 52  payload   serialized tdbn.file.v1.Model, exactly `payload length` bytes, nothing
//   after
#ifndef TDBN_CORE_IO_MODEL_FILE_H_
#define TDBN_CORE_IO_MODEL_FILE_H_

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "core/model/model.h"

namespace tdbn::io {

inline constexpr std::string_view kModelFileMagic{"TDBNMDL\0", 8};
inline constexpr uint32_t kModelFormatVersion = 1;
inline constexpr int64_t kModelHeaderBytes = 8 + 4 + 8 + 32;
inline constexpr int64_t kMaxModelFileBytes = int64_t{512} << 20;  // 512 MiB

// The whole file's bytes. INVALID_ARGUMENT if the model fails CheckModel or Model::Validate, or
// is too large.
absl::StatusOr<std::string> SerializeModelFile(const model::Model& model);

// Writes atomically: on any failure nothing is left at `path` (and a previous file is untouched).
absl::Status WriteModelFile(const model::Model& model, const std::string& path);

// Parses a whole file's bytes. Distinct errors, each saying what is wrong:
//   INVALID_ARGUMENT     not a tdbn model file (foreign magic, empty), unknown version 0,
//                        declared payload larger than kMaxModelFileBytes, inconsistent model
//   FAILED_PRECONDITION  "model format v2 is newer than this build supports (v1)"
//   DATA_LOSS            truncated, trailing bytes, checksum mismatch (corrupted), payload that
//                        does not parse
absl::StatusOr<model::Model> ParseModelFile(std::string_view bytes);

// Reads and parses `path`; errors are prefixed with the path. NOT_FOUND if it does not exist.
absl::StatusOr<model::Model> ReadModelFile(const std::string& path);

}  // namespace tdbn::io

#endif  // TDBN_CORE_IO_MODEL_FILE_H_
