// The models directory read again while serving: added, replaced, removed, and the files that fail.
#include "server/model_repository.h"

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "core/io/model_file.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/common/test_model.h"

namespace tdbn::server {
namespace {

namespace fs = std::filesystem;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

class ModelRepositoryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("repo_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path File(const std::string& name) const { return dir_ / (name + ".tdbn"); }
  // Writes the test model as `name`, dated `age` seconds ago (so that a rewrite is always seen
  // as a change, whatever the file system's clock resolution).
  void Write(const std::string& name, int age = 100) {
    ASSERT_TRUE(io::WriteModelFile(*testing::WalkRunModel(), File(name).string()).ok());
    Date(name, age);
  }
  void Date(const std::string& name, int age) {
    fs::last_write_time(File(name), fs::file_time_type::clock::now() - std::chrono::seconds(age));
  }
  void Load(ModelRepository* repo) {
    std::vector<std::string> errors;
    ASSERT_TRUE(repo->LoadDirectory(dir_.string(), io::ReadModelFile, &errors).ok());
    EXPECT_THAT(errors, IsEmpty());
  }

  fs::path dir_;
};

TEST_F(ModelRepositoryTest, ReloadAddsReplacesAndRemovesWhatTheDirectoryHolds) {
  Write("a");
  ModelRepository repo;
  Load(&repo);
  const std::shared_ptr<const model::Model> first_a = *repo.Get("a");

  absl::StatusOr<ReloadReport> r = repo.Reload();
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_THAT(r->added, IsEmpty());
  EXPECT_THAT(r->replaced, IsEmpty());
  EXPECT_THAT(r->removed, IsEmpty());
  EXPECT_EQ(*repo.Get("a"), first_a) << "an unchanged file is not loaded again";

  Write("b");
  Write("a", 50);  // rewritten: a new modification time
  r = repo.Reload();
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_THAT(r->added, ElementsAre("b"));
  EXPECT_THAT(r->replaced, ElementsAre("a"));
  EXPECT_THAT(repo.Names(), ElementsAre("a", "b"));
  EXPECT_NE(*repo.Get("a"), first_a);
  EXPECT_EQ((*repo.Get("b"))->name, "b");
  // What a session created before holds is untouched.
  EXPECT_EQ(first_a->name, "a");
  EXPECT_EQ(first_a.use_count(), 1);

  fs::remove(File("b"));
  r = repo.Reload();
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_THAT(r->removed, ElementsAre("b"));
  EXPECT_EQ(repo.Get("b").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(repo.size(), 1);
}

TEST_F(ModelRepositoryTest, AFileThatFailsToLoadKeepsItsModelAndIsReported) {
  Write("a");
  ModelRepository repo;
  Load(&repo);
  const std::shared_ptr<const model::Model> a = *repo.Get("a");
  // Caught half copied: the first kilobyte of a model file.
  fs::resize_file(File("a"), 1024);
  std::ofstream(File("junk")) << "not a model";
  absl::StatusOr<ReloadReport> r = repo.Reload();
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->errors.size(), 2u);
  EXPECT_THAT(r->errors[0], HasSubstr("a.tdbn: "));
  EXPECT_THAT(r->errors[1], HasSubstr("junk.tdbn: "));
  EXPECT_THAT(r->replaced, IsEmpty());
  EXPECT_THAT(r->added, IsEmpty());
  EXPECT_EQ(*repo.Get("a"), a);
  EXPECT_THAT(repo.Names(), ElementsAre("a"));

  Write("a", 10);  // copied in full at last
  r = repo.Reload();
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_THAT(r->replaced, ElementsAre("a"));
  EXPECT_EQ(r->errors.size(), 1u);  // junk still
}

// A skipped file's line names it once: ReadModelFile's message already starts with the path, and
// the repository prefixed it again ("m/c.tdbn: m/c.tdbn: not a tdbn model file").
TEST_F(ModelRepositoryTest, AnErrorNamesTheFileOnce) {
  std::ofstream(File("c")) << "not a model";
  const std::string path = File("c").string();
  auto count = [&](const std::string& text) {
    int n = 0;
    for (size_t at = text.find(path); at != std::string::npos; at = text.find(path, at + 1)) ++n;
    return n;
  };
  ModelRepository repo;
  std::vector<std::string> errors;
  ASSERT_TRUE(repo.LoadDirectory(dir_.string(), io::ReadModelFile, &errors).ok());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_THAT(errors[0], ::testing::StartsWith(path + ": "));
  EXPECT_EQ(count(errors[0]), 1) << errors[0];
  absl::StatusOr<ReloadReport> r = repo.Reload();
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->errors.size(), 1u);
  EXPECT_EQ(r->errors[0], errors[0]);

  // A loader whose message has the path inside (util::ReadFile's "cannot open <path>: ...") or
  // not at all: "<path>: <reason>" either way.
  for (const std::string& message : {"cannot open " + path + ": Permission denied",
                                     std::string("cannot open: Permission denied")}) {
    ModelRepository other;
    errors.clear();
    ASSERT_TRUE(other
                    .LoadDirectory(
                        dir_.string(),
                        [&](const std::string&) -> absl::StatusOr<model::Model> {
                          return absl::PermissionDeniedError(message);
                        },
                        &errors)
                    .ok());
    ASSERT_EQ(errors.size(), 1u);
    EXPECT_EQ(errors[0], path + ": cannot open: Permission denied");
  }
}

// Entries named *.tdbn that are not regular files were skipped without a word: the error code
// of the file's status was overwritten by the directory iterator's next increment.
TEST_F(ModelRepositoryTest, EntriesThatAreNotRegularFilesAreReported) {
  Write("good");
  fs::create_symlink(dir_ / "nowhere", File("dangling"));
  fs::create_symlink(File("loop2"), File("loop1"));
  fs::create_symlink(File("loop1"), File("loop2"));
  fs::create_directory(File("d"));
  ModelRepository repo;
  std::vector<std::string> errors;
  ASSERT_TRUE(repo.LoadDirectory(dir_.string(), io::ReadModelFile, &errors).ok());
  EXPECT_THAT(repo.Names(), ElementsAre("good"));
  const std::vector<std::string> expected = {
      File("d").string() + ": not a regular file (a directory)",
      File("dangling").string() + ": No such file or directory",
      File("loop1").string() + ": Too many levels of symbolic links",
      File("loop2").string() + ": Too many levels of symbolic links",
  };
  EXPECT_EQ(errors, expected);

  // Also on SIGHUP; and a served model whose file became a dangling link is removed, and said why.
  fs::rename(File("good"), dir_ / "elsewhere");
  fs::create_symlink(dir_ / "gone", File("good"));
  absl::StatusOr<ReloadReport> r = repo.Reload();
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_THAT(r->removed, ElementsAre("good"));
  ASSERT_EQ(r->errors.size(), 5u);
  EXPECT_EQ(r->errors[2], File("good").string() + ": No such file or directory");
}

TEST_F(ModelRepositoryTest, ModelsAddedInCodeAreNotTheDirectorys) {
  ModelRepository repo;
  ASSERT_TRUE(repo.Add("x", testing::WalkRunModel()).ok());
  EXPECT_EQ(repo.Reload().status().code(), absl::StatusCode::kFailedPrecondition);
  Load(&repo);
  Write("x");
  absl::StatusOr<ReloadReport> r = repo.Reload();
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->errors.size(), 1u);
  EXPECT_THAT(r->errors[0], HasSubstr("already loaded"));
  EXPECT_EQ(*repo.Get("x"), testing::WalkRunModel());
  fs::remove(File("x"));
  r = repo.Reload();
  ASSERT_TRUE(r.ok());
  EXPECT_THAT(r->removed, IsEmpty());
  EXPECT_THAT(repo.Names(), ElementsAre("x"));
}

TEST_F(ModelRepositoryTest, ADirectoryThatIsGoneChangesNothing) {
  Write("a");
  ModelRepository repo;
  Load(&repo);
  fs::remove_all(dir_);
  EXPECT_EQ(repo.Reload().status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(repo.Names(), ElementsAre("a"));
  EXPECT_TRUE(repo.Get("a").ok());
}

// Readers never see a half-swapped map (TSan runs this too).
TEST_F(ModelRepositoryTest, ReadersRunWhileItReloads) {
  Write("a");
  ModelRepository repo;
  Load(&repo);
  std::atomic<bool> stop{false};
  std::atomic<int> failures{0}, reads{0};
  std::vector<std::thread> readers;
  for (int t = 0; t < 2; ++t) {
    readers.emplace_back([&] {
      while (!stop.load()) {
        if (!repo.Get("a").ok() || repo.List().empty() || repo.size() < 1) ++failures;
        ++reads;
      }
    });
  }
  for (int i = 0; i < 10; ++i) {
    Date("a", 100 - i);
    absl::StatusOr<ReloadReport> r = repo.Reload();
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_THAT(r->replaced, ElementsAre("a"));
  }
  stop = true;
  for (auto& t : readers) t.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_GT(reads.load(), 0);
}

}  // namespace
}  // namespace tdbn::server
