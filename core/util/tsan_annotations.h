// Happens-before annotations for ThreadSanitizer at hand-offs through uninstrumented libraries
// (Debian's libgrpc): compiled to nothing unless the build has -fsanitize=thread.
//
// gRPC's callback API passes a reactor and the messages it reads and writes from the thread that
// calls Start*/Finish to the thread that runs the reactor's next callback through completion
// queues inside libgrpc, whose synchronisation TSan cannot see. Mark the edge on the reactor:
//   TDBN_HAPPENS_BEFORE(this);  right before every StartRead/StartWrite/StartCall/Finish/...
//   TDBN_HAPPENS_AFTER(this);   first line of every reaction (OnReadDone, OnWriteDone, OnDone,
//                               OnCancel, ...)
//   TDBN_TSAN_REACTION(this);   instead, first line of a reaction after which the reactor lives on
//                               (not OnDone): also releases on every return, because gRPC runs
//                               OnDone only after every other reaction has returned.
// Only edges gRPC really provides may be annotated: anything else would hide real races.
#ifndef TDBN_CORE_UTIL_TSAN_ANNOTATIONS_H_
#define TDBN_CORE_UTIL_TSAN_ANNOTATIONS_H_

#if defined(__SANITIZE_THREAD__)
#define TDBN_TSAN_ENABLED 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define TDBN_TSAN_ENABLED 1
#endif
#endif

#ifdef TDBN_TSAN_ENABLED
#include <sanitizer/tsan_interface.h>
// A release on `addr`: what this thread did so far happens before a later TDBN_HAPPENS_AFTER on
// the same address, on any thread.
#define TDBN_HAPPENS_BEFORE(addr) __tsan_release(const_cast<void*>(static_cast<const void*>(addr)))
// An acquire on `addr`: see TDBN_HAPPENS_BEFORE.
#define TDBN_HAPPENS_AFTER(addr) __tsan_acquire(const_cast<void*>(static_cast<const void*>(addr)))
// TDBN_HAPPENS_AFTER(addr) now, TDBN_HAPPENS_BEFORE(addr) when the enclosing scope ends.
#define TDBN_TSAN_REACTION(addr) \
  const ::tdbn::internal::TsanReactionScope tdbn_tsan_reaction_scope_(addr)

namespace tdbn::internal {
class TsanReactionScope {
 public:
  explicit TsanReactionScope(const void* addr) : addr_(const_cast<void*>(addr)) {
    __tsan_acquire(addr_);
  }
  ~TsanReactionScope() { __tsan_release(addr_); }
  TsanReactionScope(const TsanReactionScope&) = delete;
  TsanReactionScope& operator=(const TsanReactionScope&) = delete;

 private:
  void* const addr_;
};
}  // namespace tdbn::internal
#else
#define TDBN_HAPPENS_BEFORE(addr) static_cast<void>(0)
#define TDBN_HAPPENS_AFTER(addr) static_cast<void>(0)
#define TDBN_TSAN_REACTION(addr) static_cast<void>(0)
#endif

#endif  // TDBN_CORE_UTIL_TSAN_ANNOTATIONS_H_
