#include "tests/common/subprocess.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace tdbn::testing {
namespace {

std::string ReadWhole(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

std::string BinaryDir() {
  const char* dir = std::getenv("TDBN_BINARY_DIR");
  return dir ? dir : "build";
}

Subprocess::Subprocess(std::vector<std::string> argv, const std::filesystem::path& dir,
                       SubprocessOptions options) {
  static std::atomic<int> counter{0};
  const std::string stem = absl::StrCat("proc", getpid(), "_", counter++, "_",
                                        std::filesystem::path(argv.at(0)).filename().string());
  out_path_ = dir / (stem + ".out");
  err_path_ = dir / (stem + ".err");
  int in_pipe[2] = {-1, -1};
  if (options.pipe_stdin && pipe(in_pipe) != 0) std::abort();
  std::vector<char*> args;
  for (std::string& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  const pid_t parent = getpid();
  pid_ = fork();
  if (pid_ < 0) std::abort();
  if (pid_ == 0) {
    // Killed with the test if it crashes before its destructors run.
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(127);
    const int out = open(out_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = open(err_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(out, 1);
    dup2(err, 2);
    if (options.pipe_stdin) {
      dup2(in_pipe[0], 0);
      close(in_pipe[1]);
    } else {
      dup2(open("/dev/null", O_RDONLY), 0);
    }
    if (options.in_child) options.in_child();
    execv(args[0], args.data());
    _exit(127);
  }
  if (options.pipe_stdin) {
    close(in_pipe[0]);
    stdin_fd_ = in_pipe[1];
  }
}

Subprocess::~Subprocess() {
  CloseStdin();
  if (pid_ > 0 && !exited_) {
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
  }
}

bool Subprocess::Write(const std::string& text) {
  return stdin_fd_ >= 0 &&
         write(stdin_fd_, text.data(), text.size()) == static_cast<ssize_t>(text.size());
}

void Subprocess::CloseStdin() {
  if (stdin_fd_ >= 0) close(stdin_fd_);
  stdin_fd_ = -1;
}

void Subprocess::Signal(int sig) {
  if (!exited_) kill(pid_, sig);
}

bool Subprocess::running() { return Wait(std::chrono::milliseconds(0)) == -1; }

int Subprocess::Wait(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!exited_) {
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      exited_ = true;
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      break;
    }
    if (std::chrono::steady_clock::now() >= deadline) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return exit_code_;
}

std::string Subprocess::Stdout() const { return ReadWhole(out_path_); }
std::string Subprocess::Stderr() const { return ReadWhole(err_path_); }

long Subprocess::RssKb() const {
  std::ifstream in(absl::StrCat("/proc/", pid_, "/status"));
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) {
      long kb = -1;
      std::istringstream(line.substr(6)) >> kb;
      return kb;
    }
  }
  return -1;
}

int WaitForListeningPort(Subprocess& server, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    const std::string err = server.Stderr();
    const size_t at = err.find("listening on port ");
    if (at != std::string::npos) {
      const std::string rest = err.substr(at + 18);
      int port = 0;
      if (absl::SimpleAtoi(rest.substr(0, rest.find_first_not_of("0123456789")), &port)) {
        return port;
      }
    }
    if (!server.running()) return 0;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return 0;
}

}  // namespace tdbn::testing
