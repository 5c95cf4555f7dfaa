#include "core/util/file.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "gtest/gtest.h"

namespace tdbn::util {
namespace {

namespace fs = std::filesystem;

class FileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("tdbn_file_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    fs::permissions(dir_, fs::perms::owner_all);
    fs::remove_all(dir_);
  }
  fs::path dir_;
};

TEST_F(FileTest, WriteThenReadRoundTrips) {
  std::string path = dir_ / "a.bin";
  std::string data("x\0y\nz", 5);
  ASSERT_TRUE(WriteFileAtomically(path, data).ok());
  auto got = ReadFile(path);
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(*got, data);
}

TEST_F(FileTest, ReadMissingIsNotFound) {
  EXPECT_EQ(ReadFile(dir_ / "nope").status().code(), absl::StatusCode::kNotFound);
}

TEST_F(FileTest, ReadDirectoryIsInvalid) {
  EXPECT_EQ(ReadFile(dir_).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(FileTest, ReadOverLimitIsInvalid) {
  std::string path = dir_ / "big";
  ASSERT_TRUE(WriteFileAtomically(path, std::string(100, 'a')).ok());
  EXPECT_EQ(ReadFile(path, 99).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(ReadFile(path, 100).ok());
}

TEST_F(FileTest, FailedWriteLeavesDestinationAndNoTemporary) {
  std::string path = dir_ / "keep";
  ASSERT_TRUE(WriteFileAtomically(path, "old").ok());
  // A destination that is a non-empty directory cannot be renamed onto.
  std::string blocked = dir_ / "blocked";
  fs::create_directories(fs::path(blocked) / "child");
  EXPECT_FALSE(WriteFileAtomically(blocked, "new").ok());
  for (const auto& e : fs::directory_iterator(dir_)) {
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
  }
  EXPECT_EQ(*ReadFile(path), "old");
}

TEST_F(FileTest, UnwritableDirectoryFailsCleanly) {
  if (::geteuid() == 0) GTEST_SKIP() << "root ignores directory permissions";
  fs::permissions(dir_, fs::perms::owner_read | fs::perms::owner_exec);
  EXPECT_FALSE(WriteFileAtomically(dir_ / "x", "data").ok());
}

}  // namespace
}  // namespace tdbn::util
