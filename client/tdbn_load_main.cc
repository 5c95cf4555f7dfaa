// tdbn-load: opens N concurrent sessions, streams them for S seconds (switching control every so
// often), and reports throughput, frame lateness, gaps, errors and the client's own CPU use.
// REALTIME (--pacing realtime): each stream takes S seconds of frames at the model's fps.
// AS_FAST_AS_READ (--pacing fast): each stream reads as fast as the server sends for S seconds
// (chunks of --chunk frames); the report's steady rate counts the frames received after the first
// fifth of the run (at most 1 s), so it measures throughput rather than start-up.
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/usage.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "absl/time/time.h"
#include "client/connection_flags.h"
#include "client/motion_client.h"
#include "client/multi_stream.h"
#include "client/stats.h"
#include "tools/cli/grpc_exit.h"
#include "tools/cli/mutex_settings.h"
#include "tools/cli/usage.h"

ABSL_FLAG(absl::Duration, timeout, absl::Seconds(10), "Deadline of each unary call");
ABSL_FLAG(std::string, model, "default", "Model to stream");
ABSL_FLAG(int, sessions, 10, "Concurrent sessions (streams)");
ABSL_FLAG(double, seconds, 5, "Seconds of motion per stream");
ABSL_FLAG(std::string, pacing, "realtime", "realtime | fast");
ABSL_FLAG(int, chunk, 0, "fast: frames per message to ask for (0 = the server's default cap)");
ABSL_FLAG(absl::Duration, switch_every, absl::Seconds(2),
          "Alternate every stream between the model's first two controls this often (0 = never)");
ABSL_FLAG(int, connections, 4, "HTTP/2 connections to spread the streams over, in [1, 64]");
ABSL_FLAG(int, sessions_per_stream, 1,
          "Sessions per StreamMotion call: > 1 attaches them together (attach_many), so each "
          "server message carries a tick of all of them, as a game server hosting many characters "
          "would stream");
ABSL_FLAG(bool, json, false, "Print the report as one JSON object");

namespace {

struct StreamRecord {
  std::string session_id;
  std::unique_ptr<tdbn::MotionStream> stream;
  tdbn::client::Samples lateness;  // written only by the stream's callback
  tdbn::client::Samples steady;    // the same, from the stream's second second on
  int64_t received = 0;
  std::atomic<int64_t> fast_received{0};  // fast pacing: read by the main thread while streaming
  absl::Status status;
  // With --sessions_per_stream > 1: the shared stream (index into the groups) and the slot in it.
  int group = -1;
  uint32_t slot = 0;
};

double CpuSeconds(const timeval& t) { return t.tv_sec + t.tv_usec / 1e6; }

}  // namespace

static int RunMain(int argc, char** argv) {
  tdbn::cli::UseReleaseMutexSettings();
  tdbn::cli::SetUsage(
      "tdbn-load --sessions N --seconds S [--pacing realtime|fast] [--switch-every 2s] "
      "[--model default] [--connections 4] [--sessions-per-stream K] [--json] [--server "
      "host:port]");
  const std::vector<std::string> rest = tdbn::cli::ParseCommandLine(argc, argv);
  if (rest.size() != 1) {
    std::fprintf(stderr, "%s\n", absl::ProgramUsageMessage().data());
    return 2;
  }
  const int num_sessions = absl::GetFlag(FLAGS_sessions);
  const double seconds = absl::GetFlag(FLAGS_seconds);
  if (absl::Status s = tdbn::CheckConnectionFlags(); !s.ok()) {
    std::fprintf(stderr, "tdbn-load: %s\n", std::string(s.message()).c_str());
    return 2;
  }
  // Said, not clamped: a run with other connections than asked measures something else.
  const int num_connections = absl::GetFlag(FLAGS_connections);
  if (num_connections < 1 || num_connections > 64) {
    std::fprintf(stderr, "tdbn-load: need --connections in [1, 64], not %d\n", num_connections);
    return 2;
  }
  if (absl::GetFlag(FLAGS_switch_every) < absl::ZeroDuration()) {
    std::fprintf(stderr, "tdbn-load: --switch_every must be >= 0 (0 = never), not %s\n",
                 absl::FormatDuration(absl::GetFlag(FLAGS_switch_every)).c_str());
    return 2;
  }
  const std::string pacing_name = absl::GetFlag(FLAGS_pacing);
  const int chunk = absl::GetFlag(FLAGS_chunk);
  const int per_stream = absl::GetFlag(FLAGS_sessions_per_stream);
  if (per_stream < 1 || per_stream > 4096) {
    std::fprintf(stderr, "tdbn-load: need --sessions_per_stream in [1, 4096]\n");
    return 2;
  }
  if (num_sessions < 1 || num_sessions > 100000 || !(seconds > 0) || seconds > 3600 ||
      (pacing_name != "realtime" && pacing_name != "fast") || chunk < 0 || chunk > 4096) {
    std::fprintf(stderr,
                 "tdbn-load: need --sessions in [1, 100000], --seconds in (0, 3600], "
                 "--pacing realtime|fast, --chunk in [0, 4096]\n");
    return 2;
  }
  const tdbn::v1::Pacing pacing =
      pacing_name == "fast" ? tdbn::v1::PACING_AS_FAST_AS_READ : tdbn::v1::PACING_REALTIME;

  const tdbn::ClientOptions client_options =
      tdbn::ClientOptionsFromFlags(absl::GetFlag(FLAGS_timeout));
  std::vector<std::unique_ptr<tdbn::MotionClient>> clients;
  for (int i = 0; i < num_connections; ++i) {
    auto client = tdbn::MotionClient::Connect(client_options);
    if (!client.ok()) {
      std::fprintf(stderr, "tdbn-load: %s\n", client.status().ToString().c_str());
      return 1;
    }
    clients.push_back(std::move(*client));
  }
  auto model = clients[0]->GetModel(absl::GetFlag(FLAGS_model));
  if (!model.ok()) {
    std::fprintf(stderr, "tdbn-load: %s\n", model.status().ToString().c_str());
    return 1;
  }
  const double fps = model->fps() > 0 ? model->fps() : 40.0;
  const int64_t frames_per_stream = std::max<int64_t>(1, std::llround(seconds * fps));

  // Sessions, created from a few threads.
  std::vector<StreamRecord> records(static_cast<size_t>(num_sessions));
  std::atomic<int> next{0};
  std::atomic<int> create_errors{0};
  std::mutex error_mu;
  std::string first_error;
  auto note_error = [&](const absl::Status& s) {
    std::lock_guard<std::mutex> lock(error_mu);
    if (first_error.empty()) first_error = s.ToString();
  };
  {
    std::vector<std::thread> creators;
    for (int t = 0; t < std::min(8, num_sessions); ++t) {
      creators.emplace_back([&] {
        for (int i; (i = next.fetch_add(1)) < num_sessions;) {
          tdbn::v1::CreateSessionRequest request;
          request.set_model(model->name());
          request.set_seed(static_cast<uint64_t>(i) + 1);
          auto created = clients[i % num_connections]->CreateSession(request);
          if (!created.ok()) {
            ++create_errors;
            note_error(created.status());
            continue;
          }
          records[i].session_id = created->session_id();
        }
      });
    }
    for (std::thread& t : creators) t.join();
  }

  rusage usage_before;
  getrusage(RUSAGE_SELF, &usage_before);
  const auto start = std::chrono::steady_clock::now();
  // What every delivered frame of session i does to its record (one stream's frames, hence one
  // record's, are delivered one at a time).
  auto on_frame = [&records, fps, pacing](int i, const tdbn::ReceivedFrame& f) {
    StreamRecord& r = records[i];
    if (pacing == tdbn::v1::PACING_REALTIME) {
      r.lateness.Add(f.lateness_ms);
      if (r.received++ >= fps) r.steady.Add(f.lateness_ms);
    } else {
      r.fast_received.fetch_add(1, std::memory_order_relaxed);
    }
  };
  std::vector<std::unique_ptr<tdbn::MultiStream>> groups;
  for (int i = 0; i < num_sessions; ++i) {
    if (pacing == tdbn::v1::PACING_REALTIME) records[i].lateness.Reserve(frames_per_stream);
  }
  if (per_stream == 1) {
    for (int i = 0; i < num_sessions; ++i) {
      StreamRecord& r = records[i];
      if (r.session_id.empty()) continue;
      tdbn::StreamOptions stream_options;
      stream_options.pacing = pacing;
      // REALTIME: S seconds of frames; fast: unbounded, ended by the main thread after --seconds.
      if (pacing == tdbn::v1::PACING_REALTIME) stream_options.max_frames = frames_per_stream;
      if (pacing != tdbn::v1::PACING_REALTIME) {
        stream_options.max_frames_per_chunk = static_cast<uint32_t>(chunk);
      }
      stream_options.on_frame = [&on_frame, i](const tdbn::ReceivedFrame& f) { on_frame(i, f); };
      auto stream = clients[i % num_connections]->Stream(r.session_id, std::move(stream_options));
      if (!stream.ok()) {
        r.status = stream.status();
        continue;
      }
      r.stream = std::move(*stream);
    }
  } else {
    std::vector<int> members;
    for (int begin = 0; begin < num_sessions; begin += per_stream) {
      members.clear();
      std::vector<std::string> ids;
      for (int i = begin; i < std::min(num_sessions, begin + per_stream); ++i) {
        if (records[i].session_id.empty()) continue;
        records[i].group = static_cast<int>(groups.size());
        records[i].slot = static_cast<uint32_t>(ids.size());
        members.push_back(i);
        ids.push_back(records[i].session_id);
      }
      if (ids.empty()) continue;
      tdbn::MultiStreamOptions options;
      options.pacing = pacing;
      if (pacing == tdbn::v1::PACING_REALTIME) options.max_frames_per_session = frames_per_stream;
      if (pacing != tdbn::v1::PACING_REALTIME) {
        options.max_frames_per_chunk = static_cast<uint32_t>(chunk);
      }
      options.on_frame = [&on_frame, members](uint32_t slot, const tdbn::ReceivedFrame& f) {
        on_frame(members[slot], f);
      };
      const int connection = static_cast<int>(groups.size()) % num_connections;
      auto stream = clients[connection]->StreamMany(ids, std::move(options));
      if (!stream.ok()) {
        note_error(stream.status());
        for (int i : members) records[i].group = -1;
        continue;
      }
      groups.push_back(std::move(*stream));
    }
  }

  // Steer everyone between the first two controls until the streams end on their own (REALTIME)
  // or --seconds have passed (fast).
  const bool realtime = pacing == tdbn::v1::PACING_REALTIME;
  const absl::Duration switch_every = absl::GetFlag(FLAGS_switch_every);
  const bool can_switch = model->controls_size() >= 2 && switch_every > absl::ZeroDuration();
  const absl::Duration limit =
      realtime ? absl::Seconds(seconds) * 1.5 + absl::Seconds(10) : absl::Seconds(seconds);
  const absl::Duration warmup = std::min(absl::Seconds(seconds) / 5, absl::Seconds(1));
  auto fast_total = [&records] {
    int64_t n = 0;
    for (const StreamRecord& r : records) n += r.fast_received.load(std::memory_order_relaxed);
    return n;
  };
  const absl::Time begin = absl::Now();
  int switches = 0;
  absl::Time next_switch = begin + switch_every;
  bool warm = false;
  int64_t warm_frames = 0;
  absl::Time warm_time = begin;
  double steady_fps = 0;
  for (;;) {
    const absl::Time now = absl::Now();
    if (!realtime && !warm && now - begin >= warmup) {
      warm = true;
      warm_frames = fast_total();
      warm_time = absl::Now();
    }
    bool all_done = true;
    for (StreamRecord& r : records) {
      if (r.stream && !r.stream->WaitDone(absl::ZeroDuration())) {
        all_done = false;
        break;
      }
    }
    for (auto& g : groups) {
      if (all_done && !g->WaitDone(absl::ZeroDuration())) all_done = false;
    }
    if (all_done || now - begin >= limit) {
      if (!realtime && warm) {
        steady_fps = (fast_total() - warm_frames) / absl::ToDoubleSeconds(absl::Now() - warm_time);
      }
      break;
    }
    if (can_switch && absl::Now() >= next_switch) {
      ++switches;
      const std::string& name = model->controls(switches % 2).name();
      tdbn::v1::Control control;
      control.set_named(name);
      for (StreamRecord& r : records) {
        if (r.stream) r.stream->SetControl(control).IgnoreError();
        if (r.group >= 0) groups[r.group]->SetControl(r.slot, control).IgnoreError();
      }
      next_switch += switch_every;
    }
    absl::SleepFor(std::min(absl::Milliseconds(20),
                            std::max(limit - (absl::Now() - begin), absl::ZeroDuration())));
  }
  tdbn::client::Samples lateness, steady;
  int64_t frames = 0, gaps = 0, repeats = 0, reconnects = 0, short_streams = 0;
  int stream_errors = 0;
  auto count = [&](const tdbn::StreamCounters& c) {
    frames += c.frames;
    gaps += c.gaps;
    repeats += c.repeats;
    reconnects += c.reconnects;
    if (realtime ? c.frames < frames_per_stream : c.frames == 0) ++short_streams;
  };
  std::vector<std::vector<tdbn::StreamCounters>> group_counters(groups.size());
  for (size_t g = 0; g < groups.size(); ++g) {
    const absl::Status status = groups[g]->Finish();
    group_counters[g] = groups[g]->counters();
    if (!status.ok()) {
      ++stream_errors;
      note_error(status);
    }
  }
  for (StreamRecord& r : records) {
    if (r.group >= 0) {
      count(group_counters[r.group][r.slot]);
      continue;
    }
    if (!r.stream) {
      if (!r.session_id.empty()) {
        ++stream_errors;
        note_error(r.status);
      }
      continue;
    }
    r.status = r.stream->Finish();
    count(r.stream->counters());
    if (!r.status.ok()) {
      ++stream_errors;
      note_error(r.status);
    }
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  rusage usage_after;
  getrusage(RUSAGE_SELF, &usage_after);
  const double cpu_user = CpuSeconds(usage_after.ru_utime) - CpuSeconds(usage_before.ru_utime);
  const double cpu_system = CpuSeconds(usage_after.ru_stime) - CpuSeconds(usage_before.ru_stime);
  for (StreamRecord& r : records) {
    if (r.stream || r.group >= 0) {
      lateness.Merge(r.lateness);
      steady.Merge(r.steady);
    }
    r.stream.reset();
  }
  groups.clear();
  // The server's own view, before the sessions close: frames it generated more than a frame
  // period after their due time (so lateness it caused, as opposed to delivery or the client).
  int64_t server_late = -1, server_sent = -1;
  if (auto stats = clients[0]->GetStats(); stats.ok()) {
    server_late = stats->late_frames();
    server_sent = stats->frames_sent();
  }
  {
    std::vector<std::thread> closers;
    next = 0;
    for (int t = 0; t < std::min(8, num_sessions); ++t) {
      closers.emplace_back([&] {
        for (int i; (i = next.fetch_add(1)) < num_sessions;) {
          if (!records[i].session_id.empty()) {
            clients[i % num_connections]->CloseSession(records[i].session_id).IgnoreError();
          }
        }
      });
    }
    for (std::thread& t : closers) t.join();
  }

  const int errors = create_errors + stream_errors;
  const int64_t expected_frames = realtime ? frames_per_stream * (num_sessions - create_errors) : 0;
  if (absl::GetFlag(FLAGS_json)) {
    std::string json = absl::StrFormat(
        "{\"sessions\":%d,\"seconds\":%g,\"pacing\":\"%s\",\"connections\":%d,\"frames\":%d,"
        "\"expected_frames\":%d,\"wall_seconds\":%.3f,\"frames_per_second\":%.1f,"
        "\"lateness_ms\":{\"p50\":%.3f,\"p99\":%.3f,\"max\":%.3f,\"samples\":%d},"
        "\"steady_lateness_ms\":{\"p50\":%.3f,\"p99\":%.3f,\"max\":%.3f},"
        "\"gaps\":%d,\"repeats\":%d,\"short_streams\":%d,\"reconnects\":%d,\"switches\":%d,"
        "\"errors\":%d,\"first_error\":\"%s\",\"cpu_user_seconds\":%.3f,"
        "\"cpu_system_seconds\":%.3f,\"cpu_percent_of_one_core\":%.1f,"
        "\"steady_frames_per_second\":%.1f,\"chunk\":%d,\"server_frames_sent\":%d,"
        "\"server_late_frames\":%d,\"sessions_per_stream\":%d}",
        num_sessions, seconds, pacing_name, num_connections, frames, expected_frames, wall,
        frames / wall, realtime ? lateness.Percentile(50) : 0.0,
        realtime ? lateness.Percentile(99) : 0.0, realtime ? lateness.max() : 0.0, lateness.count(),
        steady.Percentile(50), steady.Percentile(99), steady.max(), gaps, repeats, short_streams,
        reconnects, switches, errors, absl::StrReplaceAll(first_error, {{"\"", "'"}, {"\\", "/"}}),
        cpu_user, cpu_system, 100 * (cpu_user + cpu_system) / wall, steady_fps, chunk, server_sent,
        server_late, per_stream);
    std::printf("%s\n", json.c_str());
  } else {
    std::printf("tdbn-load: %d sessions x %g s (%s pacing) over %d connections, %d per stream\n",
                num_sessions, seconds, pacing_name.c_str(), num_connections, per_stream);
    if (realtime) {
      std::printf("  frames      %lld of %lld expected in %.2f s wall = %.0f frames/s\n",
                  static_cast<long long>(frames), static_cast<long long>(expected_frames), wall,
                  frames / wall);
    } else {
      std::printf("  frames      %lld in %.2f s wall = %.0f frames/s overall\n",
                  static_cast<long long>(frames), wall, frames / wall);
      std::printf("  steady      %.0f frames/s (after the first %.2f s; chunk %s)\n", steady_fps,
                  absl::ToDoubleSeconds(warmup),
                  chunk == 0 ? "server default" : absl::StrCat(chunk).c_str());
    }
    if (realtime) {
      std::printf("  lateness    p50 %.2f ms  p99 %.2f ms  max %.2f ms  (%lld frames)\n",
                  lateness.Percentile(50), lateness.Percentile(99), lateness.max(),
                  static_cast<long long>(lateness.count()));
      std::printf("  after 1 s   p50 %.2f ms  p99 %.2f ms  max %.2f ms\n", steady.Percentile(50),
                  steady.Percentile(99), steady.max());
    }
    std::printf("  gaps %lld  repeats %lld  short streams %lld  reconnects %lld  switches %d\n",
                static_cast<long long>(gaps), static_cast<long long>(repeats),
                static_cast<long long>(short_streams), static_cast<long long>(reconnects),
                switches);
    std::printf("  errors %d%s%s\n", errors,
                first_error.empty() ? "" : "  first: ", first_error.c_str());
    std::printf("  client CPU  user %.2f s  system %.2f s  = %.0f%% of one core\n", cpu_user,
                cpu_system, 100 * (cpu_user + cpu_system) / wall);
    if (server_sent >= 0) {
      std::printf(
          "  server      %lld frames sent in all, %lld generated over a frame period late\n",
          static_cast<long long>(server_sent), static_cast<long long>(server_late));
    }
  }
  return errors == 0 && gaps == 0 && repeats == 0 && short_streams == 0 ? 0 : 1;
}

int main(int argc, char** argv) {
  return tdbn::cli::RunThenAwaitGrpcShutdown([&] { return RunMain(argc, argv); });
}
