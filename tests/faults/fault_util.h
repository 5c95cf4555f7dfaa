// What the fault tests share: a temporary directory, the walk/run test model as a models
// directory, the tdbn-server binary as a child process, and thin wrappers over the raw gRPC stub.
#ifndef TDBN_TESTS_FAULTS_FAULT_UTIL_H_
#define TDBN_TESTS_FAULTS_FAULT_UTIL_H_

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "tdbn/v1/motion_service.grpc.pb.h"
#include "tests/common/subprocess.h"

namespace tdbn::testing {

using Stub = v1::MotionService::Stub;
using Stream = grpc::ClientReaderWriter<v1::StreamMotionRequest, v1::StreamMotionResponse>;

// A fresh directory under the test temp dir, removed with everything in it on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// Writes the walk/run test model to `dir`/`name`.tdbn.
void WriteTestModel(const std::filesystem::path& dir, const std::string& name = "default");

// tdbn-server on 127.0.0.1:<free port> serving `models_dir`, its logs in `log_dir`.
class ServerProcess {
 public:
  ServerProcess(const std::filesystem::path& models_dir, const std::filesystem::path& log_dir,
                std::vector<std::string> extra_flags = {});
  int port() const { return port_; }  // 0 if it did not come up
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  Subprocess& process() { return *process_; }

 private:
  std::unique_ptr<Subprocess> process_;
  int port_ = 0;
};

std::unique_ptr<Stub> Connect(int port);
void SetDeadline(grpc::ClientContext* ctx,
                 std::chrono::milliseconds timeout = std::chrono::seconds(20));

// CreateSession on model "default" with control walk; the status if it failed.
grpc::Status TryCreateSession(Stub* stub, std::string* id, const std::string& model = "default");
std::string CreateSession(Stub* stub);  // EXPECTs success
grpc::Status GetSession(Stub* stub, const std::string& id, v1::SessionInfo* info);

// Writes an attach; if `attached` is given, also reads the Attached reply (false if none came).
bool Attach(Stream* stream, const std::string& id, v1::Pacing pacing,
            std::optional<int64_t> from_frame = std::nullopt, v1::Attached* attached = nullptr);
// Reads until `n` frames came or the stream ended.
std::vector<v1::Frame> ReadFrames(Stream* stream, int n);
// Reads whatever is left, then Finish().
grpc::Status Drain(Stream* stream);

// Polls `predicate` every 10 ms until it holds or `timeout` passes; returns its last value.
template <typename Predicate>
bool WaitFor(Predicate predicate, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!predicate()) {
    if (std::chrono::steady_clock::now() >= deadline) return predicate();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

}  // namespace tdbn::testing

#endif  // TDBN_TESTS_FAULTS_FAULT_UTIL_H_
