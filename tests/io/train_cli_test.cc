// tdbn-train end to end: a tiny recipe on the shipped data, the model read back, and the failure
// paths (bad recipe, unwritable output) exiting non-zero with one line and no file left behind.
#include <stdlib.h>
#include <sys/wait.h>

#include <filesystem>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/io/model_file.h"
#include "core/util/file.h"
#include "core/util/sha256.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace tdbn::io {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

struct ToolRun {
  int exit_code = -1;
  std::string out;
  std::string err;
};

class TrainCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* bin = std::getenv("TDBN_BINARY_DIR");
    ASSERT_NE(bin, nullptr) << "run through ctest (TDBN_BINARY_DIR unset)";
    tool_ = absl::StrCat(bin, "/tools/train/tdbn-train");
    ASSERT_TRUE(fs::exists(tool_)) << tool_;
    std::string pattern = ::testing::TempDir() + "tdbn_train_XXXXXX";
    dir_ = mkdtemp(pattern.data());
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  std::string Path(const std::string& name) const { return dir_ + "/" + name; }

  ToolRun Train(const std::string& args) const {
    const std::string cmd =
        absl::StrCat(tool_, " ", args, " >", Path("stdout"), " 2>", Path("stderr"));
    const int status = std::system(cmd.c_str());
    ToolRun run;
    run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    run.out = util::ReadFile(Path("stdout")).value_or("");
    run.err = util::ReadFile(Path("stderr")).value_or("");
    return run;
  }

  std::string WriteRecipe(const std::string& name, const std::string& text) const {
    EXPECT_TRUE(util::WriteFileAtomically(Path(name), text).ok());
    return Path(name);
  }

  std::string tool_;
  std::string dir_;
};

// Absolute paths: the recipe lives in a temp dir, the data in the source tree.
std::string TinyRecipe() {
  const std::string data = fs::absolute("data/cmu").string();
  return absl::StrCat(  //
      "name: \"tiny\"\n", "clips { skeleton: \"", data, "/35.asf\" motion: \"", data,
      "/35_01.amc\" label: \"walk\" }\n", "clips { skeleton: \"", data, "/35.asf\" motion: \"",
      data, "/35_17.amc\" label: \"run\" }\n",
      "layers { part_hidden: 8 order: 3 }\n",  //
      "control { gait_units: 4 }\n",           //
      "part_rbm { epochs: 40 batch_size: 50 }\n",
      "crbm { epochs: 40 batch_size: 50 }\n",  //
      "seed: 5\n");
}

TEST_F(TrainCliTest, TrainsATinyRecipeAndTheModelReadsBack) {
  const std::string recipe_text = TinyRecipe();
  const std::string recipe = WriteRecipe("tiny.recipe", recipe_text);
  const std::string out = Path("tiny.tdbn");
  ToolRun run = Train(absl::StrCat("--recipe ", recipe, " --out ", out, " --epochs-scale 0.1"));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_THAT(run.out, HasSubstr("wrote " + out));
  // Not a TTY: plain progress lines, every ~10% per layer, for all six layers.
  for (const char* layer : {"trunk", "left_arm", "right_arm", "left_leg", "right_leg", "crbm"}) {
    EXPECT_THAT(run.err, HasSubstr(absl::StrCat(" ", layer, ": epoch 4/4"))) << run.err;
  }
  EXPECT_EQ(run.err.find('\r'), std::string::npos);

  absl::StatusOr<model::Model> m = ReadModelFile(out);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->name, "tiny");
  EXPECT_EQ(m->code_size(), 5 * 8);
  EXPECT_EQ(m->crbm.num_control, 4);
  ASSERT_EQ(m->controls.size(), 2u);
  EXPECT_EQ(m->controls[0].name, "walk");
  EXPECT_EQ(m->controls[1].name, "run");
  ASSERT_EQ(m->seed_clips.size(), 2u);
  EXPECT_EQ(m->seed_clips[0].name, "35_01");
  EXPECT_EQ(m->layout.num_joint_channels(), 59);
  EXPECT_EQ(m->skeleton.bones.size(), 31u);
  EXPECT_EQ(m->provenance.seed, 5u);
  EXPECT_EQ(m->provenance.recipe, recipe_text);
  EXPECT_FALSE(m->provenance.library_version.empty());
  EXPECT_GT(m->provenance.created_unix_seconds, 1600000000);
  // Every file read is recorded with the digest of its bytes.
  ASSERT_EQ(m->provenance.data_sha256.size(), 3u);
  for (const char* file : {"35.asf", "35_01.amc", "35_17.amc"}) {
    EXPECT_EQ(m->provenance.data_sha256.at(file),
              util::Sha256Hex(*util::ReadFile(absl::StrCat("data/cmu/", file))))
        << file;
  }
  EXPECT_EQ(m->provenance.data_sha256.at("35.asf"),
            "2a8e2eda3c0d7d828566b2a9a8ab36b2b8b3864110574e8b73c8f069fded416c");
  EXPECT_EQ(m->hyper_parameters.at("part_rbm.epochs"), "4");  // 40 x 0.1

  // The same seed gives the same weights; --seed overrides the recipe.
  const std::string again = Path("again.tdbn");
  ASSERT_EQ(
      Train(absl::StrCat("--recipe ", recipe, " --out ", again, " --epochs-scale 0.1 --quiet"))
          .exit_code,
      0);
  absl::StatusOr<model::Model> m2 = ReadModelFile(again);
  ASSERT_TRUE(m2.ok());
  EXPECT_EQ(m2->crbm.w, m->crbm.w);
  EXPECT_EQ(m2->parts[3].w, m->parts[3].w);
  const std::string other = Path("other.tdbn");
  ASSERT_EQ(Train(absl::StrCat("--recipe ", recipe, " --out ", other,
                               " --epochs-scale 0.1 --quiet --seed 6"))
                .exit_code,
            0);
  absl::StatusOr<model::Model> m3 = ReadModelFile(other);
  ASSERT_TRUE(m3.ok());
  EXPECT_EQ(m3->provenance.seed, 6u);
  EXPECT_NE(m3->crbm.w, m->crbm.w);
}

void ExpectOneLineError(const ToolRun& run, const std::string& fragment) {
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.err, HasSubstr(fragment));
  EXPECT_THAT(run.err, ::testing::StartsWith("tdbn-train: "));
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
}

TEST_F(TrainCliTest, FailuresExitNonZeroWithOneLineAndNoFile) {
  const std::string out = Path("m.tdbn");
  ExpectOneLineError(Train("--out " + out), "--recipe is required");
  ExpectOneLineError(Train("--recipe x.recipe"), "--out is required");
  ExpectOneLineError(Train("--recipe " + Path("none.recipe") + " --out " + out), "none.recipe");

  const std::string bad = WriteRecipe("bad.recipe", "name: \"x\"\nepochz: 3\n");
  ExpectOneLineError(Train("--recipe " + bad + " --out " + out), "bad.recipe:2:");

  const std::string missing = WriteRecipe(
      "missing.recipe",
      "name: \"x\"\nclips { skeleton: \"35.asf\" motion: \"35_01.amc\" label: \"walk\" }\n");
  ExpectOneLineError(Train("--recipe " + missing + " --out " + out), "does not exist");
  // --data-root makes the same recipe find its files.
  const std::string root = fs::absolute("data/cmu").string();
  const std::string range = WriteRecipe(
      "range.recipe",
      "name: \"x\"\nclips { skeleton: \"35.asf\" motion: \"35_01.amc\" label: \"walk\" frames { "
      "first: 1 last: 100000 } }\n");
  ExpectOneLineError(Train("--recipe " + range + " --data-root " + root + " --out " + out),
                     "has 358 frames");

  const std::string tiny = WriteRecipe("tiny.recipe", TinyRecipe());
  ExpectOneLineError(Train("--recipe " + tiny + " --out " + out + " --epochs-scale 0"),
                     "--epochs-scale");
  ExpectOneLineError(
      Train("--recipe " + tiny + " --out " + Path("no/such/dir/m.tdbn") + " --epochs-scale 0.01"),
      "no/such/dir");
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(Path("no")));

  // An --out that is a directory is refused before training, not by the rename after it.
  fs::create_directory(Path("outdir"));
  const ToolRun into_dir = Train("--recipe " + tiny + " --out " + Path("outdir"));
  ExpectOneLineError(into_dir, "it is a directory");
  EXPECT_EQ(into_dir.err.find("epoch"), std::string::npos) << into_dir.err;
}

// One AMC file listed at two capture rates is two clips of different lengths: the parse cache
// must not hand the second the first's frame rate.
TEST_F(TrainCliTest, OneFileAtTwoCaptureRatesIsResampledAtEach) {
  const std::string data = fs::absolute("data/cmu").string();
  const std::string recipe = WriteRecipe(
      "rates.recipe",
      absl::StrCat(
          "name: \"rates\"\n", "clips { skeleton: \"", data, "/35.asf\" motion: \"", data,
          "/35_01.amc\" label: \"walk\" }\n", "clips { skeleton: \"", data, "/35.asf\" motion: \"",
          data, "/35_01.amc\" label: \"run\" name: \"double\" capture_fps: 240 }\n",
          "layers { part_hidden: 4 }\n", "part_rbm { epochs: 2 }\n", "crbm { epochs: 2 }\n"));
  const std::string out = Path("rates.tdbn");
  ToolRun run = Train(absl::StrCat("--recipe ", recipe, " --out ", out, " --quiet"));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  absl::StatusOr<model::Model> m = ReadModelFile(out);
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->seed_clips.size(), 2u);
  // 358 frames at 120 fps -> 120 at 40 fps; read as 240 fps -> 60.
  EXPECT_EQ(m->seed_clips[0].codes.cols(), 120);
  EXPECT_EQ(m->seed_clips[1].name, "double");
  EXPECT_EQ(m->seed_clips[1].codes.cols(), 60);
}

}  // namespace
}  // namespace tdbn::io
