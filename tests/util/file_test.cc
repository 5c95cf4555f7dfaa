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

// A link (e.g. a models/current.tdbn pointing at a versioned file) stays a link, and the file it
// points to gets the new contents; a dangling link creates its target.
TEST_F(FileTest, SymlinkIsWrittenThroughAndKept) {
  fs::create_directories(dir_ / "real");
  const std::string target = dir_ / "real" / "t.bin";
  ASSERT_TRUE(WriteFileAtomically(target, "old").ok());
  fs::create_symlink("real/t.bin", dir_ / "link");    // relative to the link's directory
  fs::create_symlink(dir_ / "link", dir_ / "link2");  // absolute, to another link
  ASSERT_TRUE(WriteFileAtomically(dir_ / "link2", "new").ok());
  EXPECT_TRUE(fs::is_symlink(dir_ / "link"));
  EXPECT_TRUE(fs::is_symlink(dir_ / "link2"));
  absl::StatusOr<std::string> written = ReadFile(target);
  ASSERT_TRUE(written.ok()) << written.status();
  EXPECT_EQ(*written, "new");
  for (const auto& e : fs::directory_iterator(dir_ / "real")) {
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
  }

  fs::create_symlink("real/later.bin", dir_ / "dangling");
  ASSERT_TRUE(WriteFileAtomically(dir_ / "dangling", "made").ok());
  EXPECT_TRUE(fs::is_symlink(dir_ / "dangling"));
  absl::StatusOr<std::string> made = ReadFile(dir_ / "real" / "later.bin");
  ASSERT_TRUE(made.ok()) << made.status();
  EXPECT_EQ(*made, "made");

  fs::create_symlink("loop", dir_ / "loop");
  EXPECT_FALSE(WriteFileAtomically(dir_ / "loop", "x").ok());
}

TEST_F(FileTest, ExistingFileKeepsItsMode) {
  const std::string path = dir_ / "private";
  ASSERT_TRUE(WriteFileAtomically(path, "old").ok());
  ASSERT_EQ(::chmod(path.c_str(), 0600), 0);
  ASSERT_TRUE(WriteFileAtomically(path, "new").ok());
  struct stat st;
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0600u);
  EXPECT_EQ(*ReadFile(path), "new");

  const mode_t umask = ::umask(022);
  const std::string fresh = dir_ / "fresh";
  ASSERT_TRUE(WriteFileAtomically(fresh, "x").ok());
  ::umask(umask);
  ASSERT_EQ(::stat(fresh.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0644u);
}

TEST_F(FileTest, MissingDirectoryNamesTheRequestedPath) {
  const std::string path = dir_ / "nope" / "x.bvh";
  const absl::Status s = WriteFileAtomically(path, "data");
  EXPECT_EQ(s.code(), absl::StatusCode::kNotFound) << s;
  EXPECT_EQ(std::string(s.message()), "cannot create " + path + ": No such file or directory");
}

}  // namespace
}  // namespace tdbn::util
