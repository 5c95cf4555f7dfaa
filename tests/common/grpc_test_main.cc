// The main of every test binary that uses gRPC in-process (instead of gtest_main's): after the
// last test and every test environment's TearDown, waits for gRPC to finish shutting down and for
// the threads started since main began to end before returning (tools/cli/grpc_exit.h says why),
// and fails the run if they do not, since then some gRPC object or thread outlived every test.
#include <cstdio>

#include "gtest/gtest.h"
#include "tools/cli/grpc_exit.h"

int main(int argc, char** argv) {
  const int threads = tdbn::cli::BaselineThreadCount();
  ::testing::InitGoogleTest(&argc, argv);
  const int result = RUN_ALL_TESTS();
  if (!tdbn::cli::AwaitGrpcShutdown(absl::Seconds(20), threads)) {
    std::fprintf(stderr,
                 "gRPC or another thread was still running 20 s after the last test: a "
                 "channel, server, call or thread was never destroyed or joined\n");
    return 1;
  }
  return result;
}
