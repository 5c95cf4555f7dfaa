// tdbn-client: list models, check health, and stream a session to BVH/CSV while steering it from a
// schedule or interactively from stdin.
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <iostream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/usage.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/time/time.h"
#include "client/command.h"
#include "client/connection_flags.h"
#include "client/control_spec.h"
#include "client/frame_export.h"
#include "client/motion_client.h"
#include "client/stats.h"
#include "core/mocap/bvh.h"
#include "core/util/file.h"
#include "tools/cli/grpc_exit.h"
#include "tools/cli/mutex_settings.h"
#include "tools/cli/usage.h"

ABSL_FLAG(absl::Duration, timeout, absl::Seconds(5), "Deadline of each unary call");
ABSL_FLAG(std::string, model, "default", "Model to stream");
ABSL_FLAG(double, seconds, 12,
          "Stream length in seconds of motion, at least one frame (0 with --interactive = until "
          "quit); at most 3600 with --csv/--bvh, which keep every frame in memory");
ABSL_FLAG(std::string, control, "",
          "Control schedule, e.g. \"0s:walk,4s:run,8s:bend\": each switch is scheduled on the "
          "server for its frame (time x fps), so it lands there with either pacing; a control "
          "without a time (\"run\", \"gait=0.4\") holds for the whole stream");
ABSL_FLAG(std::string, bvh, "",
          "Write the stream as BVH to this file, once it has completed: a stream that fails or is "
          "interrupted (SIGINT/SIGTERM) writes nothing and leaves an existing file as it was");
ABSL_FLAG(std::string, csv, "", "Write the frames as CSV to this file (like --bvh)");
ABSL_FLAG(std::string, pacing, "realtime", "realtime | fast");
ABSL_FLAG(uint64_t, seed, 0, "Session RNG seed (0 = server's choice)");
ABSL_FLAG(std::string, start_clip, "", "Seed clip name or label to start from");
ABSL_FLAG(double, transition_halflife, -1,
          "Half-life (s) of the blend over control changes, in [0, 10] (0 = the model's raw "
          "frames); negative = the model's default");
ABSL_FLAG(bool, interactive, false,
          "Read steering commands from stdin while streaming; `quit` or the end of input ends the "
          "stream and writes --csv/--bvh, Ctrl-C ends it without writing them");
ABSL_FLAG(std::string, session, "",
          "An existing session (its id): stream attaches to it and leaves it open; steer and "
          "session act on it");
ABSL_FLAG(int64_t, at_frame, -1,
          "steer: apply from this frame of the session instead of its next one (-1 = next)");

namespace {

using tdbn::MotionClient;
using tdbn::MotionStream;
using tdbn::ReceivedFrame;
using tdbn::client::Command;

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "tdbn-client: %s\n", status.ToString().c_str());
  return kExitFailure;
}

// A mistake in the command line, said before anything is sent: "tdbn-client: <message>", exit 2.
int UsageError(absl::string_view message) {
  std::fprintf(stderr, "tdbn-client: %s\n", std::string(message).c_str());
  return kExitUsage;
}

absl::StatusOr<std::unique_ptr<MotionClient>> ConnectFromFlags() {
  return MotionClient::Connect(tdbn::ClientOptionsFromFlags(absl::GetFlag(FLAGS_timeout)));
}

int RunModels() {
  auto client = ConnectFromFlags();
  if (!client.ok()) return Fail(client.status());
  auto models = (*client)->ListModels();
  if (!models.ok()) return Fail(models.status());
  std::printf("%-20s %6s  %-24s %8s  %-11s  %s\n", "NAME", "FPS", "CONTROLS", "CHANNELS",
              "ROOT_MOTION", "CONTROL_LAYER");
  for (const tdbn::v1::ModelInfo& m : *models) {
    std::vector<std::string> controls;
    for (const auto& c : m.controls()) controls.push_back(c.name());
    const float prior = m.generation().control_prior();
    const std::string control_layer =
        prior > 0 ? absl::StrCat("inferred (prior ", prior, ")") : std::string("clamped");
    std::printf("%-20s %6.1f  %-24s %8d  %-11s  %s\n", m.name().c_str(), m.fps(),
                absl::StrJoin(controls, ",").c_str(), m.joint_channels_size(),
                m.root_motion() ? "yes" : "no", control_layer.c_str());
  }
  return kExitOk;
}

// The model's named controls, to refuse a typo before it is sent (the server would end the
// stream on it).
std::vector<std::string> ControlNames(const tdbn::v1::ModelInfo& model) {
  std::vector<std::string> names;
  for (const auto& control : model.controls()) names.push_back(control.name());
  return names;
}

// `tdbn-client steer --session ID CONTROL`: UpdateControl from this connection while another
// streams the session.
int RunSteer(const std::vector<std::string>& words) {
  const std::string session_id = absl::GetFlag(FLAGS_session);
  const int64_t at_frame = absl::GetFlag(FLAGS_at_frame);
  if (session_id.empty() || words.empty() || at_frame < -1) {
    return UsageError(
        "usage: tdbn-client steer --session ID [--at_frame N] CONTROL (e.g. run, gait 0.4, "
        "walk=0.7,run=0.3)");
  }
  absl::StatusOr<tdbn::client::ControlSpec> control =
      tdbn::client::ParseControlSpec(absl::StrJoin(words, " "));
  if (!control.ok()) {
    return UsageError(absl::StrCat("steer: ", control.status().message()));
  }
  auto client = ConnectFromFlags();
  if (!client.ok()) return Fail(client.status());
  absl::StatusOr<tdbn::v1::SessionInfo> info = (*client)->GetSession(session_id);
  if (!info.ok()) return Fail(info.status());
  absl::StatusOr<tdbn::v1::ModelInfo> model = (*client)->GetModel(info->model());
  if (!model.ok()) return Fail(model.status());
  if (absl::Status s = tdbn::client::CheckControlNames(*control, ControlNames(*model)); !s.ok()) {
    return UsageError(absl::StrCat("steer: ", s.message()));
  }
  absl::StatusOr<int64_t> applies =
      (*client)->UpdateControl(session_id, tdbn::ToProto(*control),
                               at_frame >= 0 ? std::optional<int64_t>(at_frame) : std::nullopt);
  if (!applies.ok()) return Fail(applies.status());
  std::printf("session %s: %s from frame %lld\n", session_id.c_str(), control->ToString().c_str(),
              static_cast<long long>(*applies));
  return kExitOk;
}

int RunSession() {
  const std::string session_id = absl::GetFlag(FLAGS_session);
  if (session_id.empty()) return UsageError("usage: tdbn-client session --session ID");
  auto client = ConnectFromFlags();
  if (!client.ok()) return Fail(client.status());
  absl::StatusOr<tdbn::v1::SessionInfo> info = (*client)->GetSession(session_id);
  if (!info.ok()) return Fail(info.status());
  std::printf("session            %s\n", info->session_id().c_str());
  std::printf("model              %s\n", info->model().c_str());
  std::printf("next_frame         %lld\n", static_cast<long long>(info->next_frame()));
  std::printf("control            %s\n", tdbn::ControlToString(info->control()).c_str());
  std::printf("attached           %s\n", info->attached() ? "yes" : "no");
  std::printf("pacing             %s\n", tdbn::v1::Pacing_Name(info->pacing()).c_str());
  std::printf("paused             %s\n", info->paused() ? "yes" : "no");
  std::printf("retained_from      %lld\n", static_cast<long long>(info->retained_from()));
  std::printf("scheduled_changes  %d\n", info->scheduled_changes());
  std::printf("idle_seconds       %.1f\n", info->idle_seconds());
  std::printf("seed               %llu\n", static_cast<unsigned long long>(info->seed()));
  return kExitOk;
}

int RunStats() {
  auto client = ConnectFromFlags();
  if (!client.ok()) return Fail(client.status());
  absl::StatusOr<tdbn::v1::GetStatsResponse> stats = (*client)->GetStats();
  if (!stats.ok()) return Fail(stats.status());
  std::printf(
      "sessions %d (attached %d, created %lld, evicted %lld)  frames sent %lld  late %lld  "
      "uptime %.0f s\n",
      stats->sessions(), stats->attached_sessions(),
      static_cast<long long>(stats->sessions_created()),
      static_cast<long long>(stats->sessions_evicted()),
      static_cast<long long>(stats->frames_sent()), static_cast<long long>(stats->late_frames()),
      stats->uptime_seconds());
  if (stats->streams_size() == 0) return kExitOk;
  std::printf("%-34s %-12s %-16s %12s %8s %9s %9s\n", "SESSION", "MODEL", "PACING", "FRAMES",
              "LATE", "LAG_MS", "MAX_LAG");
  for (const tdbn::v1::StreamStats& st : stats->streams()) {
    std::printf("%-34s %-12s %-16s %12lld %8lld %9.2f %9.2f\n", st.session_id().c_str(),
                st.model().c_str(), tdbn::v1::Pacing_Name(st.pacing()).c_str(),
                static_cast<long long>(st.frames_sent()), static_cast<long long>(st.late_frames()),
                st.lag_ms(), st.max_lag_ms());
  }
  return kExitOk;
}

int RunHealth() {
  auto client = ConnectFromFlags();
  if (!client.ok()) return Fail(client.status());
  absl::StatusOr<bool> serving = (*client)->CheckHealth();
  if (!serving.ok()) {
    std::printf("NOT_SERVING (%s)\n", serving.status().ToString().c_str());
    return kExitFailure;
  }
  std::printf("%s\n", *serving ? "SERVING" : "NOT_SERVING");
  return *serving ? kExitOk : kExitFailure;
}

// Reads stdin lines on its own thread (poll with a timeout, so it can be stopped); EOF = quit.
class StdinReader {
 public:
  StdinReader() : thread_([this] { Run(); }) {}
  ~StdinReader() {
    stop_ = true;
    thread_.join();
  }
  std::vector<std::string> Take() {
    std::lock_guard<std::mutex> lock(mu_);
    std::vector<std::string> out(lines_.begin(), lines_.end());
    lines_.clear();
    return out;
  }

 private:
  void Run() {
    std::string buffer;
    char chunk[4096];
    while (!stop_) {
      pollfd fd = {STDIN_FILENO, POLLIN, 0};
      const int ready = poll(&fd, 1, 100);
      if (ready <= 0) continue;
      const ssize_t n = read(STDIN_FILENO, chunk, sizeof(chunk));
      if (n <= 0) {
        if (!buffer.empty()) Push(buffer);
        Push("quit");
        return;
      }
      buffer.append(chunk, static_cast<size_t>(n));
      size_t newline;
      while ((newline = buffer.find('\n')) != std::string::npos) {
        Push(buffer.substr(0, newline));
        buffer.erase(0, newline + 1);
      }
      if (buffer.size() > 65536) buffer.clear();  // a line that long is not a command
    }
  }
  void Push(std::string line) {
    std::lock_guard<std::mutex> lock(mu_);
    lines_.push_back(std::move(line));
  }

  std::atomic<bool> stop_{false};
  std::mutex mu_;
  std::deque<std::string> lines_;
  std::thread thread_;
};

// The control segments of a stream, built as frames arrive so that the summary needs no frame
// kept (frames are kept only when they are to be written).
struct Segment {
  std::string control;
  int64_t first = 0;
  int64_t last = 0;
};

void AddToSegments(const tdbn::v1::Frame& frame, std::vector<Segment>* segments) {
  std::string c = tdbn::ControlToString(frame.control());
  if (segments->empty() || segments->back().control != c) {
    segments->push_back({std::move(c), frame.index(), frame.index()});
  }
  segments->back().last = frame.index();
}

// Every frame of a stream written to --csv/--bvh is held in memory until the end (~1 KB with its
// CSV row and BVH line), so such a stream is limited to an hour of motion (~150 MB at 40 fps):
// a day's worth, with --pacing fast, ran out of memory before writing anything.
constexpr double kMaxExportSeconds = 3600;

// A destination that cannot be written is found before the stream, not after it: the file is
// written through a temporary in its directory, so that directory must exist and be writable.
absl::Status CheckOutputPath(const std::string& flag, const std::string& path) {
  if (path.empty()) return absl::OkStatus();
  struct stat st;
  if (stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    return absl::InvalidArgumentError(absl::StrCat(flag, " ", path, ": is a directory"));
  }
  const size_t slash = path.find_last_of('/');
  const std::string dir =
      slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  if (stat(dir.c_str(), &st) != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(flag, " ", path, ": directory ", dir, " does not exist"));
  }
  if (!S_ISDIR(st.st_mode)) {
    return absl::InvalidArgumentError(
        absl::StrCat(flag, " ", path, ": ", dir, " is not a directory"));
  }
  if (access(dir.c_str(), W_OK | X_OK) != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(flag, " ", path, ": directory ", dir, " is not writable"));
  }
  return absl::OkStatus();
}

// SIGINT/SIGTERM while a stream runs: the loop sees it, ends the stream and closes the session it
// made instead of dying with the session left open on the server.
std::atomic<int> stop_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "read and written in a signal handler");

extern "C" void OnStopSignal(int sig) { stop_signal.store(sig); }

void HandleStopSignals() {
  struct sigaction action = {};
  action.sa_handler = OnStopSignal;
  sigemptyset(&action.sa_mask);
  // A second Ctrl-C kills the process at once, for a server that does not answer.
  action.sa_flags = SA_RESTART | SA_RESETHAND;
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

// Frames in the seed clip a perturbation replays from: the server refuses (and ends the stream
// on) a delay or duration longer than that. For a session made elsewhere the clip is unknown, so
// the shortest clip's length is the bound that never ends its stream.
int PerturbFrameLimit(const tdbn::v1::ModelInfo& model, bool created, const std::string& start) {
  if (model.seed_clips().empty()) return 0;
  int shortest = model.seed_clips(0).num_frames();
  for (const auto& clip : model.seed_clips()) shortest = std::min(shortest, clip.num_frames());
  if (!created) return shortest;
  // As the server picks it: by name, then by label; empty = the first control's label.
  const std::string wanted =
      start.empty() ? (model.controls().empty() ? "" : model.controls(0).name()) : start;
  for (const auto& clip : model.seed_clips()) {
    if (clip.name() == wanted) return clip.num_frames();
  }
  for (const auto& clip : model.seed_clips()) {
    if (clip.label() == wanted) return clip.num_frames();
  }
  return model.seed_clips(0).num_frames();
}

int RunStream() {
  const bool interactive = absl::GetFlag(FLAGS_interactive);
  const double seconds = absl::GetFlag(FLAGS_seconds);
  if (!(seconds >= 0) || seconds > 24 * 3600 || (seconds == 0 && !interactive)) {
    return UsageError("--seconds must be in (0, 86400] (0 only with --interactive)");
  }
  const std::string csv_path = absl::GetFlag(FLAGS_csv);
  const std::string bvh_path = absl::GetFlag(FLAGS_bvh);
  const bool keep_frames = !csv_path.empty() || !bvh_path.empty();
  if (keep_frames && seconds > kMaxExportSeconds) {
    return UsageError(absl::StrCat("--seconds ", seconds, " with --csv/--bvh: at most ",
                                   kMaxExportSeconds,
                                   " (every frame is kept in memory until it is written)"));
  }
  if (absl::Status s = CheckOutputPath("--csv", csv_path); !s.ok()) return UsageError(s.message());
  if (absl::Status s = CheckOutputPath("--bvh", bvh_path); !s.ok()) return UsageError(s.message());
  if (const double h = absl::GetFlag(FLAGS_transition_halflife); !std::isfinite(h)) {
    return UsageError(absl::StrCat("--transition_halflife must be a number of seconds, not ", h));
  }
  const std::string pacing_name = absl::GetFlag(FLAGS_pacing);
  tdbn::v1::Pacing pacing;
  if (pacing_name == "realtime") {
    pacing = tdbn::v1::PACING_REALTIME;
  } else if (pacing_name == "fast") {
    pacing = tdbn::v1::PACING_AS_FAST_AS_READ;
  } else {
    return UsageError(absl::StrCat("--pacing must be realtime or fast, not '", pacing_name, "'"));
  }
  auto schedule = tdbn::client::ParseControlSchedule(absl::GetFlag(FLAGS_control));
  if (!schedule.ok()) {
    return UsageError(absl::StrCat("--control: ", schedule.status().message()));
  }

  auto client = ConnectFromFlags();
  if (!client.ok()) return Fail(client.status());
  // With --session the stream attaches to a session someone else made (and may steer).
  const std::string existing = absl::GetFlag(FLAGS_session);
  std::optional<tdbn::v1::SessionInfo> existing_info;
  if (!existing.empty()) {
    if (absl::GetFlag(FLAGS_seed) != 0 || !absl::GetFlag(FLAGS_start_clip).empty() ||
        absl::GetFlag(FLAGS_transition_halflife) >= 0) {
      return UsageError(
          "--seed, --start_clip and --transition_halflife make a new session; they do not go "
          "with --session");
    }
    absl::StatusOr<tdbn::v1::SessionInfo> info = (*client)->GetSession(existing);
    if (!info.ok()) return Fail(info.status());
    existing_info = *std::move(info);
    const std::string model_flag = absl::GetFlag(FLAGS_model);
    if (model_flag != "default" && model_flag != existing_info->model()) {
      return UsageError(absl::StrCat("--model ", model_flag, ": session ", existing,
                                     " streams model ", existing_info->model()));
    }
    // The attach would fail, and the schedule, sent before it, would already have steered the
    // other client's stream.
    if (existing_info->attached()) {
      return Fail(absl::FailedPreconditionError(
          absl::StrCat("session ", existing,
                       " is streamed by another client; nothing was sent (steer it with "
                       "`tdbn-client steer`)")));
    }
  }
  auto model =
      (*client)->GetModel(existing_info ? existing_info->model() : absl::GetFlag(FLAGS_model));
  if (!model.ok()) return Fail(model.status());
  // Check exportability before streaming, not after.
  auto mapper = tdbn::client::ChannelMapper::Create(*model);
  if (!mapper.ok() && !bvh_path.empty()) return Fail(mapper.status());
  const double fps = model->fps() > 0 ? model->fps() : 40.0;
  // 0 frames would mean "no limit" to the stream.
  const int64_t max_frames = static_cast<int64_t>(std::llround(seconds * fps));
  if (seconds > 0 && max_frames < 1) {
    return UsageError(absl::StrCat("--seconds ", seconds, " is less than one frame at ", fps,
                                   " fps (at least ", 1 / fps, ")"));
  }
  // An interactive stream "until quit" that keeps its frames stops at the same bound.
  const int64_t frame_limit =
      max_frames > 0
          ? max_frames
          : (keep_frames ? static_cast<int64_t>(std::llround(kMaxExportSeconds * fps)) : 0);
  // A control this model does not have would end the stream when its time came: refuse it now.
  const std::vector<std::string> control_names = ControlNames(*model);
  for (const tdbn::client::ScheduledControl& entry : *schedule) {
    if (absl::Status s = tdbn::client::CheckControlNames(entry.control, control_names); !s.ok()) {
      return UsageError(absl::StrCat("--control: at ", entry.at_seconds, "s: ", s.message()));
    }
  }
  const int64_t first_frame = existing_info ? existing_info->next_frame() : 0;
  absl::StatusOr<std::vector<int64_t>> schedule_frames =
      tdbn::client::ScheduleFrames(*schedule, fps, first_frame);
  if (!schedule_frames.ok()) {
    return UsageError(absl::StrCat("--control: ", schedule_frames.status().message()));
  }
  const int perturb_limit =
      PerturbFrameLimit(*model, !existing_info, absl::GetFlag(FLAGS_start_clip));

  HandleStopSignals();
  tdbn::v1::SessionInfo session_info;
  size_t next_entry = 0;
  if (existing_info) {
    session_info = *existing_info;
  } else {
    tdbn::v1::CreateSessionRequest create;
    create.set_model(model->name());
    create.set_seed(absl::GetFlag(FLAGS_seed));
    create.set_start_clip(absl::GetFlag(FLAGS_start_clip));
    if (const double h = absl::GetFlag(FLAGS_transition_halflife); h >= 0) {
      create.set_transition_halflife_s(static_cast<float>(h));  // the server checks the range
    }
    if (!schedule->empty() && (*schedule)[0].at_seconds == 0) {
      *create.mutable_initial_control() = tdbn::ToProto((*schedule)[0].control);
      next_entry = 1;
    }
    auto session = (*client)->CreateSession(create);
    if (!session.ok()) return Fail(session.status());
    session_info = session->session();
  }
  const std::string session_id = session_info.session_id();
  // The session this command made is closed however it ends (an error, a signal); one given by
  // --session is its owner's to close.
  bool session_open = !existing_info;
  auto close_session = [&] {
    if (!session_open) return;
    session_open = false;
    if (auto closed = (*client)->CloseSession(session_id); !closed.ok()) {
      std::fprintf(stderr, "tdbn-client: warning: %s\n", closed.status().ToString().c_str());
    }
  };
  auto fail = [&](const absl::Status& status) {
    close_session();
    return Fail(status);
  };
  auto interrupted = [&] {
    const int sig = stop_signal.load();
    close_session();
    std::fprintf(stderr, "tdbn-client: %s: stopped before streaming; nothing written\n",
                 sig == SIGINT ? "SIGINT" : "SIGTERM");
    return 128 + sig;
  };
  // Another terminal can steer it while this one streams: tdbn-client steer --session ID run.
  std::fprintf(stderr, "session %s\n", session_id.c_str());
  // The rest of the schedule is sent before attaching, each change for its exact frame: switches
  // then land where the schedule says whatever the pacing (with AS_FAST_AS_READ the server
  // generates far ahead of what this loop has read).
  for (; next_entry < schedule->size(); ++next_entry) {
    if (stop_signal.load() != 0) return interrupted();
    const tdbn::client::ScheduledControl& entry = (*schedule)[next_entry];
    const int64_t at_frame =
        session_info.next_frame() + ((*schedule_frames)[next_entry] - first_frame);
    if (auto applies = (*client)->UpdateControl(session_id, tdbn::ToProto(entry.control), at_frame);
        !applies.ok()) {
      return fail(applies.status());
    }
  }
  if (stop_signal.load() != 0) return interrupted();

  tdbn::StreamOptions stream_options;
  stream_options.pacing = pacing;
  stream_options.max_frames = frame_limit;
  auto stream = (*client)->Stream(session_id, stream_options);
  if (!stream.ok()) return fail(stream.status());

  std::unique_ptr<StdinReader> stdin_reader;
  if (interactive) stdin_reader = std::make_unique<StdinReader>();
  const bool tty = isatty(STDERR_FILENO);
  std::vector<tdbn::v1::Frame> frames;
  std::vector<Segment> segments;
  int64_t received_frames = 0;
  tdbn::client::Samples lateness;
  const auto start = std::chrono::steady_clock::now();
  auto last_status = start;
  int64_t frames_at_last_status = 0;
  double last_lateness = 0;
  std::string current_control = tdbn::ControlToString(session_info.control());
  bool quit = false;
  int signal_received = 0;
  auto say = [&](const std::string& line) {
    std::fprintf(stderr, "%s%s\n", tty ? "\r\033[K" : "", line.c_str());
  };

  while (!quit) {
    if ((signal_received = stop_signal.load()) != 0) break;
    std::optional<ReceivedFrame> received = (*stream)->Next(absl::Milliseconds(50));
    if (received) {
      if (pacing == tdbn::v1::PACING_REALTIME) lateness.Add(received->lateness_ms);
      last_lateness = received->lateness_ms;
      current_control = tdbn::ControlToString(received->frame.control());
      AddToSegments(received->frame, &segments);
      ++received_frames;
      if (keep_frames) frames.push_back(std::move(received->frame));
    } else if ((*stream)->Done()) {
      break;
    }
    if (stdin_reader) {
      for (const std::string& line : stdin_reader->Take()) {
        absl::StatusOr<Command> command = tdbn::client::ParseCommand(line);
        if (!command.ok()) {
          say(absl::StrCat("? ", command.status().message()));
          continue;
        }
        absl::Status sent;
        switch (command->kind) {
          case Command::Kind::kNone:
            break;
          case Command::Kind::kHelp:
            say(tdbn::client::CommandHelp());
            break;
          case Command::Kind::kQuit:
            quit = true;
            break;
          case Command::Kind::kControl:
            if (absl::Status s = tdbn::client::CheckControlNames(command->control, control_names);
                !s.ok()) {
              say(absl::StrCat("? ", s.message()));  // a typo must not end the stream
              break;
            }
            sent = (*stream)->SetControl(command->control);
            say(absl::StrCat("> control ", command->control.ToString()));
            break;
          case Command::Kind::kPerturb: {
            const int delay = command->delay_frames.value_or(22);
            const int duration = command->duration_frames.value_or(static_cast<int>(fps));
            if (delay > perturb_limit || duration > perturb_limit) {
              say(absl::StrCat("? perturb: delay ", delay, " and duration ", duration,
                               " must each be at most ", perturb_limit,
                               " frames (the seed clip's length)"));
              break;
            }
            sent = (*stream)->Perturb(tdbn::BodyPartFromName(command->part), delay, duration);
            say(absl::StrCat("> perturb ", command->part, " delay ", delay, " for ", duration));
            break;
          }
          case Command::Kind::kPause:
            sent = (*stream)->Pause();
            say("> pause");
            break;
          case Command::Kind::kResume:
            sent = (*stream)->Resume();
            say("> resume");
            break;
        }
        if (!sent.ok()) say(sent.ToString());
      }
    }
    const auto now = std::chrono::steady_clock::now();
    const double since = std::chrono::duration<double>(now - last_status).count();
    if (interactive && since >= (tty ? 0.25 : 1.0)) {
      const double rate = (received_frames - frames_at_last_status) / since;
      const std::string line =
          absl::StrFormat("frames %d  fps %.1f  lag %.1f ms  control %s", received_frames, rate,
                          last_lateness, current_control);
      if (tty) {
        std::fprintf(stderr, "\r\033[K%s", line.c_str());
      } else {
        std::fprintf(stderr, "%s\n", line.c_str());
      }
      last_status = now;
      frames_at_last_status = received_frames;
    }
  }
  if (tty && interactive) std::fprintf(stderr, "\n");
  const absl::Status stream_status = (*stream)->Finish();
  const tdbn::StreamCounters counters = (*stream)->counters();
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  stream->reset();
  stdin_reader.reset();
  close_session();

  // Outputs only for a stream that ended as asked (its frames, `quit` or end of input) with no
  // gap or repeat: a failed or interrupted one leaves existing files as they were rather than
  // replacing them with a part of a motion.
  int exit_code = kExitOk;
  if (!stream_status.ok()) exit_code = Fail(stream_status);
  if (counters.gaps != 0 || counters.repeats != 0) exit_code = kExitFailure;
  if (signal_received != 0) {
    std::fprintf(stderr, "tdbn-client: %s: stream ended early\n",
                 signal_received == SIGINT ? "SIGINT" : "SIGTERM");
    exit_code = 128 + signal_received;
  }
  if (interactive && max_frames == 0 && frame_limit > 0 && received_frames >= frame_limit) {
    std::fprintf(stderr, "tdbn-client: stopped at %g s of motion, the most --csv/--bvh keep\n",
                 kMaxExportSeconds);
  }
  if (keep_frames && exit_code != kExitOk) {
    std::vector<std::string> outputs;
    for (const std::string* p : {&csv_path, &bvh_path}) {
      if (!p->empty()) outputs.push_back(*p);
    }
    std::fprintf(stderr,
                 "tdbn-client: the stream did not complete: not written: %s (an existing file is "
                 "left as it was)\n",
                 absl::StrJoin(outputs, ", ").c_str());
  } else if (keep_frames) {
    std::string csv_text, bvh_text;
    if (!csv_path.empty()) csv_text = tdbn::client::FormatFramesCsv(*model, frames);
    if (!bvh_path.empty()) {
      auto motion = tdbn::client::FramesToMotion(*model, frames);
      if (!motion.ok()) {
        exit_code = Fail(motion.status());
      } else {
        tdbn::mocap::BvhWriteOptions bvh_options;
        bvh_options.scale = tdbn::client::BvhScaleCentimetres(mapper->skeleton());
        absl::StatusOr<std::string> bvh =
            tdbn::mocap::FormatBvh(mapper->skeleton(), *motion, bvh_options);
        if (bvh.ok()) {
          bvh_text = *std::move(bvh);
        } else {
          exit_code = Fail(bvh.status());
        }
      }
    }
    if (exit_code == kExitOk && !csv_path.empty()) {
      if (absl::Status s = tdbn::util::WriteFileAtomically(csv_path, csv_text); !s.ok()) {
        exit_code = Fail(s);
      }
    }
    if (exit_code == kExitOk && !bvh_path.empty()) {
      if (absl::Status s = tdbn::util::WriteFileAtomically(bvh_path, bvh_text); !s.ok()) {
        exit_code = Fail(s);
      }
    }
  }

  std::printf("session %s: %lld frames (%.2f s of motion at %.0f fps) in %.2f s wall\n",
              session_id.c_str(), static_cast<long long>(received_frames), received_frames / fps,
              fps, wall);
  for (const Segment& s : segments) {
    std::printf("  frames %6lld..%-6lld %6.2f s  %s\n", static_cast<long long>(s.first),
                static_cast<long long>(s.last), (s.last - s.first + 1) / fps, s.control.c_str());
  }
  if (pacing == tdbn::v1::PACING_REALTIME && lateness.count() > 0) {
    std::printf("  lateness ms: p50 %.2f  p99 %.2f  max %.2f\n", lateness.Percentile(50),
                lateness.Percentile(99), lateness.max());
  }
  std::printf("  gaps %lld  repeats %lld  reconnects %lld\n", static_cast<long long>(counters.gaps),
              static_cast<long long>(counters.repeats),
              static_cast<long long>(counters.reconnects));
  return exit_code;
}

}  // namespace

static int RunMain(int argc, char** argv) {
  tdbn::cli::UseReleaseMutexSettings();
  tdbn::cli::SetUsage(
      "tdbn-client models | health | stats | stream [--model M --seconds S --control SCHEDULE "
      "--bvh F --csv F --pacing realtime|fast --seed N --interactive --session ID] | steer "
      "--session ID [--at_frame N] CONTROL | session --session ID [--server host:port --token T "
      "--tls_ca F]");
  const std::vector<std::string> args = tdbn::cli::ParseCommandLine(argc, argv);
  const std::string command = args.size() >= 2 ? args[1] : "";
  if (absl::Status s = tdbn::CheckConnectionFlags(); !s.ok()) return UsageError(s.message());
  if (command == "steer") return RunSteer(std::vector<std::string>(args.begin() + 2, args.end()));
  if (args.size() != 2) {
    std::fprintf(stderr, "%s\n", absl::ProgramUsageMessage().data());
    return kExitUsage;
  }
  if (command == "models") return RunModels();
  if (command == "health") return RunHealth();
  if (command == "stream") return RunStream();
  if (command == "session") return RunSession();
  if (command == "stats") return RunStats();
  std::fprintf(stderr, "tdbn-client: unknown command '%s'\n%s\n", command.c_str(),
               absl::ProgramUsageMessage().data());
  return kExitUsage;
}

int main(int argc, char** argv) {
  return tdbn::cli::RunThenAwaitGrpcShutdown([&] { return RunMain(argc, argv); });
}
