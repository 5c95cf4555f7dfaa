// Translation between the wire types (tdbn.v1) and the core model types: controls, body parts,
// model descriptions and frames. Validation errors name the offending request field.
#ifndef TDBN_SERVER_CONVERT_H_
#define TDBN_SERVER_CONVERT_H_

#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/data/layout.h"
#include "core/model/generator.h"
#include "core/model/model.h"
#include "tdbn/v1/motion_service.pb.h"

namespace tdbn::server {

// A validated control: what the client asked for, the model mix, and the clamped pattern.
struct ResolvedControl {
  v1::Control proto;
  model::ControlMix mix;
  model::VectorF pattern;
};

// Validates `control` against `model`. INVALID_ARGUMENT naming `field` (e.g. "set_control.gait")
// when no kind is set, a name is unknown, a weight is not finite or outside [0, 1], names repeat,
// or gait is used on a model with fewer than two controls.
absl::StatusOr<ResolvedControl> ResolveControl(const v1::Control& control,
                                               const model::Model& model, absl::string_view field);

// The model's first control at weight 1 (the default when a request leaves the control unset).
absl::StatusOr<ResolvedControl> DefaultControl(const model::Model& model);

absl::StatusOr<data::BodyPart> ToBodyPart(v1::BodyPart part, absl::string_view field);
v1::BodyPart ToProtoBodyPart(data::BodyPart part);
v1::Dof ToProtoDof(mocap::Dof dof);

v1::ModelInfo ToModelInfo(const std::string& name, const model::Model& model);

// Sets every field of `out` (which may be a reused frame) from a generated frame; `control` is
// the control that produced it.
void ToProtoFrame(const model::Frame& frame, const ResolvedControl& control, double fps,
                  bool root_motion, int64_t server_time_unix_ns, v1::Frame* out);

}  // namespace tdbn::server

#endif  // TDBN_SERVER_CONVERT_H_
