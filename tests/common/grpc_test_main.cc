// The main of every test binary that uses gRPC in-process (instead of gtest_main's): after the
// last test and every test environment's TearDown, waits for gRPC to finish shutting down before
// returning (tools/cli/grpc_exit.h says why), and fails the run if it does not, since then some
// gRPC object outlived every test.
#include <cstdio>

#include "gtest/gtest.h"
#include "tools/cli/grpc_exit.h"

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  const int result = RUN_ALL_TESTS();
  if (!tdbn::cli::AwaitGrpcShutdown(absl::Seconds(20))) {
    std::fprintf(stderr,
                 "gRPC was still running 20 s after the last test: a channel, server or call "
                 "was never destroyed\n");
    return 1;
  }
  return result;
}
