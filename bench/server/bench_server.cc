// Server throughput end to end: a real tdbn-server child on a loopback port driven by real
// tdbn-load children (--json). Reports the most REALTIME sessions held with p99 frame lateness
// under 5 ms (search over N with short runs), AS_FAST_AS_READ frames/s for 1 and 64 sessions, and
// the server's RSS. Server and load client run on the same machine and share its cores, so every
// figure is for both together; the machine (nproc, CPU model) is printed in the context.
//
// Environment: TDBN_BENCH_SECONDS (seconds per run, default 5), TDBN_BENCH_MAX_SESSIONS (search
// cap, default 4000), TDBN_BENCH_MODELS (model directory, default <source>/models),
// TDBN_BENCH_CPU_IDLE=1 (let the CPUs idle; see KeepCpusOutOfIdle), TDBN_BENCH_SERVER_FLAGS and
// TDBN_BENCH_LOAD_FLAGS (extra flags for tdbn-server / tdbn-load, separated by spaces, e.g.
// "--realtime_lead=15ms" and "--connections=1"; printed in the context).
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

std::string EnvOr(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? v : fallback;
}

// argv followed by the extra flags in environment variable `name` (separated by spaces).
std::vector<std::string> WithEnvFlags(std::vector<std::string> argv, const char* name) {
  std::istringstream in(EnvOr(name, ""));
  for (std::string w; in >> w;) argv.push_back(w);
  return argv;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A child process with stdout and stderr in files; killed and reaped when destroyed.
class Child {
 public:
  Child(const std::vector<std::string>& argv, const std::string& tag)
      : out_(std::string("/tmp/bench_server.") + std::to_string(getpid()) + "." + tag + ".out"),
        err_(std::string("/tmp/bench_server.") + std::to_string(getpid()) + "." + tag + ".err") {
    pid_ = fork();
    if (pid_ == 0) {
      const int out = open(out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int err = open(err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int in = open("/dev/null", O_RDONLY);
      dup2(in, 0);
      dup2(out, 1);
      dup2(err, 2);
      std::vector<char*> args;
      for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
  }
  ~Child() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    std::remove(out_.c_str());
    std::remove(err_.c_str());
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  int Wait() {
    int status = 0;
    waitpid(pid_, &status, 0);
    exited_ = true;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  void Terminate() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGTERM);
      Wait();
    }
  }
  pid_t pid() const { return pid_; }
  std::string Stdout() const { return ReadAll(out_); }
  std::string Stderr() const { return ReadAll(err_); }
  // "VmRSS" or "VmHWM" from /proc, MiB (-1 if unreadable).
  double MemoryMb(const std::string& field) const {
    std::ifstream in("/proc/" + std::to_string(pid_) + "/status");
    std::string line;
    while (std::getline(in, line)) {
      if (line.rfind(field + ":", 0) == 0) return std::stod(line.substr(field.size() + 1)) / 1024;
    }
    return -1;
  }

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
  std::string out_, err_;
};

// A running tdbn-server on an ephemeral loopback port.
class Server {
 public:
  Server()
      : child_(WithEnvFlags(
                   {TDBN_SERVER_BIN, "--models=" + EnvOr("TDBN_BENCH_MODELS", TDBN_MODELS_DIR),
                    "--listen=127.0.0.1:0", "--max_sessions=100000", "--stall_timeout=60s"},
                   "TDBN_BENCH_SERVER_FLAGS"),
               "server") {
    for (int i = 0; i < 400 && port_ == 0; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(25));
      const std::string log = child_.Stderr();
      const size_t at = log.find("listening on port ");
      if (at != std::string::npos) port_ = std::atoi(log.c_str() + at + 18);
    }
  }
  ~Server() { child_.Terminate(); }
  int port() const { return port_; }
  Child& child() { return child_; }

 private:
  Child child_;
  int port_ = 0;
};

// The number after "key": in a flat JSON object (the first one after `after`, if given).
std::optional<double> JsonNumber(const std::string& json, const std::string& key,
                                 const std::string& after = "") {
  size_t from = 0;
  if (!after.empty()) {
    from = json.find("\"" + after + "\"");
    if (from == std::string::npos) return std::nullopt;
  }
  const size_t at = json.find("\"" + key + "\":", from);
  if (at == std::string::npos) return std::nullopt;
  return std::strtod(json.c_str() + at + key.size() + 3, nullptr);
}

struct LoadResult {
  bool ok = false;
  std::string error;
  double p99_ms = 0, steady_p99_ms = 0, frames_per_second = 0, steady_fps = 0;
  double gaps = 0, errors = 0, client_cpu_percent = 0;
  double server_rss_mb = 0, server_hwm_mb = 0, server_cpu_percent = 0;
};

double ProcessCpuSeconds(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t close = stat.rfind(')');
  if (close == std::string::npos) return 0;
  std::istringstream fields(stat.substr(close + 2));
  std::string f;
  double utime = 0, stime = 0;
  for (int i = 3; fields >> f; ++i) {
    if (i == 14) utime = std::stod(f);
    if (i == 15) {
      stime = std::stod(f);
      break;
    }
  }
  return (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

// One run on a fresh server: tdbn-load with `sessions` sessions for the run length, `per_stream`
// of them to a StreamMotion call (attach_many when > 1).
LoadResult RunLoad(int sessions, bool realtime, int chunk = 0, int per_stream = 1) {
  LoadResult r;
  Server server;
  if (server.port() == 0) {
    r.error = "tdbn-server did not start: " + server.child().Stderr();
    return r;
  }
  const double cpu_before = ProcessCpuSeconds(server.child().pid());
  const auto start = std::chrono::steady_clock::now();
  Child load(WithEnvFlags({TDBN_LOAD_BIN, "--server=127.0.0.1:" + std::to_string(server.port()),
                           "--sessions=" + std::to_string(sessions),
                           "--seconds=" + EnvOr("TDBN_BENCH_SECONDS", "5"),
                           realtime ? "--pacing=realtime" : "--pacing=fast",
                           "--chunk=" + std::to_string(chunk),
                           "--sessions_per_stream=" + std::to_string(per_stream), "--json"},
                          "TDBN_BENCH_LOAD_FLAGS"),
             "load");
  load.Wait();
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  r.server_cpu_percent = 100 * (ProcessCpuSeconds(server.child().pid()) - cpu_before) / wall;
  r.server_rss_mb = server.child().MemoryMb("VmRSS");
  r.server_hwm_mb = server.child().MemoryMb("VmHWM");
  const std::string json = load.Stdout();
  const auto fps = JsonNumber(json, "frames_per_second");
  if (!fps) {
    r.error = "tdbn-load gave no report: " + load.Stderr();
    return r;
  }
  r.frames_per_second = *fps;
  r.steady_fps = JsonNumber(json, "steady_frames_per_second").value_or(0);
  r.p99_ms = JsonNumber(json, "p99", "lateness_ms").value_or(0);
  r.steady_p99_ms = JsonNumber(json, "p99", "steady_lateness_ms").value_or(0);
  r.gaps = JsonNumber(json, "gaps").value_or(0);
  r.errors = JsonNumber(json, "errors").value_or(0) + JsonNumber(json, "short_streams").value_or(0);
  r.client_cpu_percent = JsonNumber(json, "cpu_percent_of_one_core").value_or(0);
  r.ok = true;
  return r;
}

// Held: no errors, no gaps, every stream complete, and p99 lateness after each stream's first
// second under 5 ms.
bool Held(const LoadResult& r) {
  return r.ok && r.errors == 0 && r.gaps == 0 && r.steady_p99_ms < 5.0;
}

// A run that misses is repeated once: on a machine shared with other jobs one short run can miss
// because of them, and the question is what the server holds, not what the neighbours do.
LoadResult RunRealtime(int sessions, int per_stream) {
  for (int attempt = 0;; ++attempt) {
    LoadResult r = RunLoad(sessions, /*realtime=*/true, 0, per_stream);
    std::fprintf(stderr,
                 "  realtime %5d sessions (%d per stream): p99 %.2f ms (after 1 s %.2f ms), %.0f "
                 "frames/s, server "
                 "CPU %.0f%%, client CPU %.0f%% of one core, RSS %.1f MB%s\n",
                 sessions, per_stream, r.p99_ms, r.steady_p99_ms, r.frames_per_second,
                 r.server_cpu_percent, r.client_cpu_percent, r.server_rss_mb,
                 r.ok ? (Held(r) ? "  held" : "  not held") : ("  " + r.error).c_str());
    if (Held(r) || attempt == 1) return r;
  }
}

// Arg: sessions per stream (1: a call per session; 100: attach_many, a game server's many
// characters).
void BM_RealtimeSessionsAtP99Under5ms(benchmark::State& state) {
  const int cap = std::stoi(EnvOr("TDBN_BENCH_MAX_SESSIONS", "4000"));
  const int per_stream = static_cast<int>(state.range(0));
  int good = 0, bad = 0;
  LoadResult at_good;
  for (auto _ : state) {
    // Double from 50 until N is not held, then bisect to within 10%.
    for (int n = 50; n <= cap; n *= 2) {
      LoadResult r = RunRealtime(n, per_stream);
      if (!Held(r)) {
        bad = n;
        break;
      }
      good = n;
      at_good = r;
    }
    while (bad > 0 && bad - good > std::max(10, good / 10)) {
      const int n = (good + bad) / 2;
      LoadResult r = RunRealtime(n, per_stream);
      if (Held(r)) {
        good = n;
        at_good = r;
      } else {
        bad = n;
      }
    }
  }
  state.counters["sessions_held"] = good;
  state.counters["first_not_held"] = bad;
  state.counters["p99_ms"] = at_good.p99_ms;
  state.counters["steady_p99_ms"] = at_good.steady_p99_ms;
  state.counters["frames_per_s"] = at_good.frames_per_second;
  state.counters["server_rss_MB"] = at_good.server_rss_mb;
  state.counters["server_cpu_pct"] = at_good.server_cpu_percent;
  state.counters["client_cpu_pct"] = at_good.client_cpu_percent;
}

void BM_AsFastAsRead(benchmark::State& state) {
  LoadResult r;
  for (auto _ : state)
    r = RunLoad(static_cast<int>(state.range(0)), /*realtime=*/false,
                static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  if (!r.ok || r.errors > 0 || r.gaps > 0) {
    state.SkipWithError(r.ok ? "errors or gaps in the stream" : r.error.c_str());
    return;
  }
  state.counters["frames_per_s"] = r.steady_fps;
  state.counters["server_rss_MB"] = r.server_rss_mb;
  state.counters["server_cpu_pct"] = r.server_cpu_percent;
  state.counters["client_cpu_pct"] = r.client_cpu_percent;
}

BENCHMARK(BM_RealtimeSessionsAtP99Under5ms)
    ->ArgNames({"per_stream"})
    ->Arg(1)
    ->Arg(100)
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
BENCHMARK(BM_AsFastAsRead)
    ->ArgNames({"sessions", "chunk", "per_stream"})
    ->Args({1, 64, 1})
    ->Args({64, 64, 1})
    ->Args({64, 64, 64})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

// On this project's VMs a CPU that goes idle takes milliseconds to wake now and then, so a lightly
// loaded run (100 REALTIME sessions on one call: p99 6-9 ms) missed where a busier one held, and
// the capacity search stopped there. Holding /dev/cpu_dma_latency at 0 (what latency-sensitive
// deployments do, e.g. tuned's latency-performance profile) keeps the CPUs out of idle states
// while the bench runs: the same run gave p99 1.9-3.0 ms. Needs root; the context says what held.
std::string KeepCpusOutOfIdle() {
  if (EnvOr("TDBN_BENCH_CPU_IDLE", "0") == "1") return "allowed (TDBN_BENCH_CPU_IDLE=1)";
  const int fd = open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
  if (fd < 0) return "allowed (/dev/cpu_dma_latency cannot be opened; needs root)";
  const int32_t zero = 0;
  if (write(fd, &zero, sizeof(zero)) != static_cast<ssize_t>(sizeof(zero))) {
    close(fd);
    return "allowed (writing /dev/cpu_dma_latency failed)";
  }
  // Kept open until the process exits: closing it drops the request.
  return "kept out of idle states (/dev/cpu_dma_latency held at 0 us)";
}

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  }
  return "unknown";
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::AddCustomContext("nproc", std::to_string(std::thread::hardware_concurrency()));
  benchmark::AddCustomContext("cpu_model", CpuModel());
  benchmark::AddCustomContext("cpu_idle", KeepCpusOutOfIdle());
  benchmark::AddCustomContext("setup",
                              "tdbn-server and tdbn-load are separate processes on this machine "
                              "over loopback TCP and share its cores");
  benchmark::AddCustomContext("server_flags", EnvOr("TDBN_BENCH_SERVER_FLAGS", "(defaults)"));
  benchmark::AddCustomContext("load_flags", EnvOr("TDBN_BENCH_LOAD_FLAGS", "(defaults)"));
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
