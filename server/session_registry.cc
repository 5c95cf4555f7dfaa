#include "server/session_registry.h"

#include <utility>

#include "absl/random/random.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace tdbn::server {

SessionRegistry::SessionRegistry(const ModelRepository* models, RegistryOptions options,
                                 EventLog log)
    : models_(models),
      options_(std::move(options)),
      log_(std::move(log)),
      wakeups_(std::make_shared<SessionWakeups>(options_.pacing_shards)) {}

void SessionRegistry::LogEvent(const Session& session, absl::string_view event,
                               absl::string_view detail) {
  if (log_) {
    log_(absl::StrCat("session ", session.id(), " ", event, " model=", session.model_name(),
                      detail.empty() ? "" : " ", detail));
  }
}

absl::StatusOr<std::shared_ptr<Session>> SessionRegistry::Create(
    const v1::CreateSessionRequest& request, int64_t now_ns) {
  absl::StatusOr<std::shared_ptr<const model::Model>> model = models_->Get(request.model());
  if (!model.ok()) return model.status();
  {
    tdbn::MutexLock lock(&mu_);
    if (shutting_down_) return absl::UnavailableError("server shutting down");
    if (static_cast<int>(sessions_.size()) >= options_.max_sessions) {
      return absl::ResourceExhaustedError(
          absl::StrCat("session limit reached (", options_.max_sessions, " open sessions)"));
    }
  }
  absl::BitGen bitgen;
  const std::string id = absl::StrFormat("%016x%016x", absl::Uniform<uint64_t>(bitgen),
                                         absl::Uniform<uint64_t>(bitgen));
  uint64_t seed = request.seed();
  while (seed == 0) seed = absl::Uniform<uint64_t>(bitgen);
  absl::StatusOr<std::unique_ptr<Session>> session = Session::Create(
      id, request.model(), *model, request, seed, options_.limits, now_ns, wakeups_);
  if (!session.ok()) return session.status();
  std::shared_ptr<Session> shared = *std::move(session);
  {
    tdbn::MutexLock lock(&mu_);
    if (shutting_down_) return absl::UnavailableError("server shutting down");
    // Re-checked: creation ran unlocked, so a burst may have filled the registry meanwhile.
    if (static_cast<int>(sessions_.size()) >= options_.max_sessions) {
      return absl::ResourceExhaustedError(
          absl::StrCat("session limit reached (", options_.max_sessions, " open sessions)"));
    }
    sessions_.emplace(id, shared);
    ++created_;
  }
  LogEvent(*shared, "create", absl::StrCat("seed=", seed));
  return shared;
}

absl::StatusOr<std::shared_ptr<Session>> SessionRegistry::Get(absl::string_view id) const {
  tdbn::MutexLock lock(&mu_);
  auto it = sessions_.find(id);
  if (it == sessions_.end()) {
    return absl::NotFoundError(absl::StrCat("session \"", id, "\" not found"));
  }
  return it->second;
}

absl::StatusOr<int64_t> SessionRegistry::Close(absl::string_view id) {
  std::shared_ptr<Session> session;
  {
    tdbn::MutexLock lock(&mu_);
    auto it = sessions_.find(id);
    if (it == sessions_.end()) {
      return absl::NotFoundError(absl::StrCat("session \"", id, "\" not found"));
    }
    session = std::move(it->second);
    sessions_.erase(it);
  }
  std::shared_ptr<StreamSink> sink = session->Close();
  {
    tdbn::MutexLock lock(&mu_);
    session->TakeCounterDeltas(&frames_sent_, &late_frames_);
  }
  if (sink) sink->OnSessionEnded(absl::CancelledError(absl::StrCat("session ", id, " closed")));
  LogEvent(*session, "close");
  return session->Info(0).next_frame();
}

int SessionRegistry::EvictIdle(int64_t now_ns) {
  std::vector<std::shared_ptr<Session>> evicted;
  {
    tdbn::MutexLock lock(&mu_);
    for (auto it = sessions_.begin(); it != sessions_.end();) {
      if (it->second->MarkClosedIfIdleSince(now_ns - options_.idle_ttl_ns)) {
        evicted.push_back(std::move(it->second));
        it = sessions_.erase(it);
      } else {
        ++it;
      }
    }
    evicted_ += static_cast<int64_t>(evicted.size());
  }
  for (const auto& s : evicted) {
    s->Close();  // no stream can have attached since it was marked closed
    {
      tdbn::MutexLock lock(&mu_);
      s->TakeCounterDeltas(&frames_sent_, &late_frames_);
    }
    LogEvent(*s, "evict", "reason=idle");
  }
  return static_cast<int>(evicted.size());
}

void SessionRegistry::Shutdown(const absl::Status& status) {
  std::vector<std::shared_ptr<Session>> all;
  {
    tdbn::MutexLock lock(&mu_);
    shutting_down_ = true;
    for (const auto& [id, s] : sessions_) all.push_back(s);
  }
  for (const auto& s : all) {
    // The session stays registered (counters, GetSession) but its stream ends.
    if (std::shared_ptr<StreamSink> sink = s->Close()) sink->OnSessionEnded(status);
  }
}

int SessionRegistry::ShardFor(v1::Pacing pacing) {
  const int fast_loops = wakeups_->shards() - 1;
  if (pacing != v1::PACING_AS_FAST_AS_READ || fast_loops < 1) return 0;
  return 1 + static_cast<int>(next_shard_.fetch_add(1, std::memory_order_relaxed) %
                              static_cast<uint32_t>(fast_loops));
}

std::vector<std::shared_ptr<Session>> SessionRegistry::Snapshot(int shard) const {
  std::vector<std::shared_ptr<Session>> out;
  tdbn::MutexLock lock(&mu_);
  if (shard == kAllShards) out.reserve(sessions_.size());
  for (const auto& [id, s] : sessions_) {
    if (shard == kAllShards || s->shard() == shard) out.push_back(s);
  }
  return out;
}

SessionRegistry::Totals SessionRegistry::totals() {
  Totals t;
  std::vector<std::shared_ptr<Session>> all = Snapshot();
  tdbn::MutexLock lock(&mu_);
  for (const auto& s : all) {
    s->TakeCounterDeltas(&frames_sent_, &late_frames_);
    if (s->attached()) ++t.attached;
  }
  t.sessions = static_cast<int>(sessions_.size());
  t.created = created_;
  t.evicted = evicted_;
  t.frames_sent = frames_sent_;
  t.late_frames = late_frames_;
  return t;
}

}  // namespace tdbn::server
