// Conversion between the in-memory model (core/model/model.h) and its protobuf form, the payload of
// a .tdbn file (proto/tdbn/file/v1/model.proto).
#ifndef TDBN_CORE_IO_MODEL_PROTO_H_
#define TDBN_CORE_IO_MODEL_PROTO_H_

#include "absl/status/statusor.h"
#include "core/model/model.h"
#include "tdbn/file/v1/model.pb.h"

namespace tdbn::io {

// Copies every field. The model is not checked here (see CheckModel).
void ModelToProto(const model::Model& model, tdbn::file::v1::Model* proto);

// Fails with INVALID_ARGUMENT when the message cannot describe a model at all: a matrix whose
// data size is not rows x cols, an unknown enum value, not five parts or parts out of order.
// Semantic consistency (shapes against each other) is CheckModel's job.
absl::StatusOr<model::Model> ModelFromProto(const tdbn::file::v1::Model& proto);

}  // namespace tdbn::io

#endif  // TDBN_CORE_IO_MODEL_PROTO_H_
