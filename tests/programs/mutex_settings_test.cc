#include "tools/cli/mutex_settings.h"

#include "absl/synchronization/mutex.h"
#include "gtest/gtest.h"

namespace tdbn::cli {
namespace {

// Takes two mutexes in one order, then in the other: no thread ever waits, but abseil's deadlock
// detection sees a cycle in the lock graph and aborts.
void InvertLockOrder() {
  absl::Mutex a, b;
  {
    absl::MutexLock la(&a);
    absl::MutexLock lb(&b);
  }
  {
    absl::MutexLock lb(&b);
    absl::MutexLock la(&a);
  }
}

TEST(MutexSettingsTest, ReleaseBuildsSkipAbseilsDeadlockChecksOthersKeepThem) {
  // The premise: this abseil (Debian's, built without NDEBUG) checks every lock by default.
  EXPECT_DEATH(InvertLockOrder(), "deadlock");
  UseReleaseMutexSettings();
#ifdef NDEBUG
  InvertLockOrder();  // would abort if the checks still ran
#else
  EXPECT_DEATH(InvertLockOrder(), "deadlock");  // debug and sanitizer builds keep them
#endif
}

}  // namespace
}  // namespace tdbn::cli
