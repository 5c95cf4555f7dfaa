#include "tools/cli/mutex_settings.h"

#include "absl/synchronization/mutex.h"

namespace tdbn::cli {

void UseReleaseMutexSettings() {
#ifdef NDEBUG
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
#endif
}

}  // namespace tdbn::cli
