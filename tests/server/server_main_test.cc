// The tdbn-server binary's flags, run as a child process: a flag the server cannot honour exits 2
// with one line saying what is wrong, before anything listens.
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/common/subprocess.h"

namespace tdbn::testing {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

class ServerFlagsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    binary_ = BinaryDir() + "/server/tdbn-server";
    if (!fs::exists(binary_)) GTEST_SKIP() << binary_ << " not built";
    dir_ = fs::path(::testing::TempDir()) /
           ("server_flags_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_ / "models");  // no models: the server still starts
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs tdbn-server with `flags` (after --models and a default --listen of 127.0.0.1:0); its
  // exit code, stderr in `log`.
  int Run(const std::vector<std::string>& flags, std::string* log) {
    std::vector<std::string> argv = {binary_, "--models", (dir_ / "models").string(),
                                     "--listen=127.0.0.1:0"};
    argv.insert(argv.end(), flags.begin(), flags.end());
    Subprocess server(argv, dir_);
    const int code = server.Wait(std::chrono::seconds(20));
    *log = server.Stderr();
    return code;
  }

  // Expects exit 2 with `expected` in the log and nothing listening.
  void ExpectRefused(const std::vector<std::string>& flags, const std::string& expected) {
    std::string log;
    std::string args;
    for (const std::string& f : flags) args += f + " ";
    EXPECT_EQ(Run(flags, &log), 2) << args << "\n" << log;
    EXPECT_THAT(log, HasSubstr(expected)) << args;
    EXPECT_THAT(log, Not(HasSubstr("listening on"))) << args;
  }

  std::string binary_;
  fs::path dir_;
};

// gRPC took the port modulo 2^16 (":70000" listened on 4464, ":65536" on any free port) and a
// missing one as 443.
TEST_F(ServerFlagsTest, AListenAddressWithABadOrMissingPortExits2) {
  ExpectRefused({"--listen=127.0.0.1:70000"},
                "listen \"127.0.0.1:70000\": port \"70000\" is not a number in [0, 65535]");
  ExpectRefused({"--listen=127.0.0.1:65536"}, "port \"65536\" is not a number in [0, 65535]");
  ExpectRefused({"--listen=127.0.0.1:"}, "listen \"127.0.0.1:\": no port");
  ExpectRefused({"--listen=[::]:"}, "listen \"[::]:\": no port");
  ExpectRefused({"--listen=::1:50051"}, "an IPv6 address needs brackets");
  ExpectRefused({"--listen=[::1"}, "listen \"[::1\": no ']' after '['");
  ExpectRefused({"--listen=[::1]50051"}, "listen \"[::1]50051\": expected ':PORT' after ']'");
  ExpectRefused({"--listen=[::1]"}, "listen \"[::1]\": no port");
  ExpectRefused({"--listen=:50051"}, "listen \":50051\": no host");
}

// --shutdown_deadline was never checked: negative acted as 0, and "inf" overflowed the deadline
// arithmetic (the server gave up on open calls ~1 s after SIGTERM).
TEST_F(ServerFlagsTest, AShutdownDeadlineThatIsNegativeInfiniteOrOverAnHourExits2) {
  for (const char* bad : {"-1s", "inf", "2h"}) {
    ExpectRefused({std::string("--shutdown_deadline=") + bad},
                  "shutdown_deadline must be in [0, 1h]");
  }
}

// With one of --tls_cert / --tls_key the server tried to read the other's empty path: "TLS:
// NOT_FOUND: cannot open : No such file or directory".
TEST_F(ServerFlagsTest, OnlyOneOfTlsCertAndTlsKeyExits2SayingBothAreNeeded) {
  std::ofstream(dir_ / "some.pem") << "x";
  const std::string pem = (dir_ / "some.pem").string();
  ExpectRefused({"--tls_cert=" + pem}, "--tls_cert and --tls_key must be given together");
  ExpectRefused({"--tls_key=" + pem}, "--tls_cert and --tls_key must be given together");
}

// A pair that cannot serve: with --tls_reload_interval the server started and logged "listening
// (TLS)" and every handshake failed; without it the error blamed the address ("cannot listen on
// 127.0.0.1:..."). Both now exit 2 naming the TLS files.
TEST_F(ServerFlagsTest, ABadTlsPairExits2NamingTheFilesWithOrWithoutReload) {
  if (std::system("openssl version > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "openssl not found: cannot generate a test certificate";
  }
  for (const char* name : {"a", "b"}) {
    const std::string cmd =
        std::string("openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost ") +
        "-keyout " + (dir_ / name).string() + "-key.pem -out " + (dir_ / name).string() +
        "-cert.pem > /dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
  }
  std::ofstream(dir_ / "garbage.pem") << "not PEM at all\n";
  const std::string cert = (dir_ / "a-cert.pem").string(), key = (dir_ / "a-key.pem").string(),
                    other_key = (dir_ / "b-key.pem").string(),
                    garbage = (dir_ / "garbage.pem").string();
  for (const std::vector<std::string>& reload :
       {std::vector<std::string>{}, std::vector<std::string>{"--tls_reload_interval=1s"}}) {
    auto with = [&](std::vector<std::string> flags) {
      flags.insert(flags.end(), reload.begin(), reload.end());
      return flags;
    };
    ExpectRefused(with({"--tls_cert=" + cert, "--tls_key=" + other_key}),
                  "TLS: tls_cert " + cert + " and tls_key " + other_key + " do not match");
    ExpectRefused(with({"--tls_cert=" + garbage, "--tls_key=" + key}),
                  "TLS: tls_cert " + garbage + ": no PEM certificate");
    ExpectRefused(with({"--tls_cert=" + cert, "--tls_key=" + garbage}),
                  "TLS: tls_key " + garbage + ": no unencrypted PEM private key");
  }
  // The good pair, with reload, serves.
  Subprocess server({binary_, "--models", (dir_ / "models").string(), "--listen=127.0.0.1:0",
                     "--tls_cert=" + cert, "--tls_key=" + key, "--tls_reload_interval=1s"},
                    dir_);
  EXPECT_NE(WaitForListeningPort(server), 0) << server.Stderr();
  EXPECT_THAT(server.Stderr(), HasSubstr("(TLS)"));
}

}  // namespace
}  // namespace tdbn::testing
