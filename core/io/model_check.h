// Structural checks of an in-memory model: every matrix shape consistent with the layout, the part
// sizes and the CRBM sizes, every index in range, every value finite. Run once on load and save.
#ifndef TDBN_CORE_IO_MODEL_CHECK_H_
#define TDBN_CORE_IO_MODEL_CHECK_H_

#include "absl/status/status.h"
#include "core/model/model.h"

namespace tdbn::io {

// OK, or INVALID_ARGUMENT naming the first inconsistency (e.g. "crbm.a is 150x300, expected
// 150x450").
absl::Status CheckModel(const model::Model& model);

}  // namespace tdbn::io

#endif  // TDBN_CORE_IO_MODEL_CHECK_H_
