// tools/cli/grpc_exit.h: a channel that failed to connect keeps gRPC running on its own threads
// after the program dropped it, and AwaitGrpcShutdown waits that out, gRPC's clean-up thread
// included.
#include "tools/cli/grpc_exit.h"

#include <grpc/grpc.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <string>

#include "gtest/gtest.h"

namespace tdbn::cli {
namespace {

// A loopback port nothing listens on: bound, never listened on, kept bound while the test runs.
class ClosedPort {
 public:
  ClosedPort() : fd_(socket(AF_INET, SOCK_STREAM, 0)) {
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof addr;
    if (fd_ < 0 || bind(fd_, reinterpret_cast<sockaddr*>(&addr), len) != 0 ||
        getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
      port_ = -1;
    } else {
      port_ = ntohs(addr.sin_port);
    }
  }
  ~ClosedPort() {
    if (fd_ >= 0) close(fd_);
  }
  int port() const { return port_; }

 private:
  int fd_;
  int port_ = -1;
};

TEST(GrpcExit, ReturnsAtOnceWhenGrpcIsNotRunning) {
  ASSERT_FALSE(grpc_is_initialized());
  EXPECT_TRUE(AwaitGrpcShutdown(absl::ZeroDuration(), BaselineThreadCount()));
  EXPECT_EQ(RunThenAwaitGrpcShutdown([] { return 3; }, absl::ZeroDuration()), 3);
}

TEST(GrpcExit, WaitsForTheCleanUpAChannelLeftToGrpcsThreads) {
  ClosedPort closed;
  ASSERT_GT(closed.port(), 0);
  const int threads = BaselineThreadCount();
  ASSERT_GE(threads, 1);
  {
    grpc::ChannelArguments args;
    args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 300);
    auto channel = grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(closed.port()),
                                             grpc::InsecureChannelCredentials(), args);
    // One connection attempt, refused: the subchannel's backoff timer now holds gRPC.
    EXPECT_FALSE(channel->WaitForConnected(std::chrono::system_clock::now() +
                                           std::chrono::milliseconds(100)));
  }
  EXPECT_TRUE(grpc_is_initialized()) << "the backoff timer no longer outlives the channel: "
                                        "this test no longer shows the hazard";
  EXPECT_GT(ThreadCount(), threads) << "gRPC's threads";
  EXPECT_TRUE(AwaitGrpcShutdown(absl::Seconds(10), threads));
  EXPECT_FALSE(grpc_is_initialized());
  EXPECT_EQ(ThreadCount(), threads) << "gRPC's clean-up thread had not ended";
}

}  // namespace
}  // namespace tdbn::cli
