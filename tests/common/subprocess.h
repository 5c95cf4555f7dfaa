// A child process for integration tests: argv exec'd with stdout/stderr captured to files, stdin
// from /dev/null or a pipe; always killed and reaped on destruction, and killed by the kernel if
// the creating thread dies first (PR_SET_PDEATHSIG), so a failing or crashing test leaves no stray
// server behind. Plus the helpers tests use to find the binaries and a server's port.
#ifndef TDBN_TESTS_COMMON_SUBPROCESS_H_
#define TDBN_TESTS_COMMON_SUBPROCESS_H_

#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace tdbn::testing {

// The build tree (env TDBN_BINARY_DIR, set by CTest; "build" otherwise).
std::string BinaryDir();

struct SubprocessOptions {
  bool pipe_stdin = false;
  // Runs in the child between fork and exec (e.g. setrlimit); async-signal-safe calls only.
  std::function<void()> in_child;

  static SubprocessOptions StdinPipe() {
    SubprocessOptions options;
    options.pipe_stdin = true;
    return options;
  }
};

class Subprocess {
 public:
  // Output goes to files named after the process in `dir`.
  Subprocess(std::vector<std::string> argv, const std::filesystem::path& dir,
             SubprocessOptions options = {});
  ~Subprocess();  // SIGKILL + reap if still running
  Subprocess(const Subprocess&) = delete;
  Subprocess& operator=(const Subprocess&) = delete;

  pid_t pid() const { return pid_; }
  bool Write(const std::string& text);
  void CloseStdin();
  void Signal(int sig);
  // Exit code (128 + signal if killed by one), or -1 on timeout (the process keeps running).
  int Wait(std::chrono::milliseconds timeout = std::chrono::seconds(60));
  bool running();
  std::string Stdout() const;
  std::string Stderr() const;
  // Resident set size from /proc, KiB (-1 if it cannot be read).
  long RssKb() const;

 private:
  pid_t pid_ = -1;
  int stdin_fd_ = -1;
  bool exited_ = false;
  int exit_code_ = -1;
  std::filesystem::path out_path_, err_path_;
};

// Waits for a tdbn-server child to log "listening on port N"; returns N, or 0 on timeout or if
// the process exited first.
int WaitForListeningPort(Subprocess& server,
                         std::chrono::milliseconds timeout = std::chrono::seconds(20));

}  // namespace tdbn::testing

#endif  // TDBN_TESTS_COMMON_SUBPROCESS_H_
