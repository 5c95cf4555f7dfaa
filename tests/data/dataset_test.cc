#include "core/data/dataset.h"

#include <cmath>

#include "core/data/clip_library.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace tdbn::data {
namespace {

using ::testing::HasSubstr;

ClipFile File(const std::string& asf, const std::string& amc, const std::string& label) {
  ClipFile f;
  f.skeleton_path = asf;
  f.motion_path = amc;
  f.label = label;
  return f;
}

std::vector<ClipFile> Clips() {
  std::vector<ClipFile> files;
  for (const char* walk : {"35_01", "35_02", "35_03"}) {
    files.push_back(File("data/cmu/35.asf", std::string("data/cmu/") + walk + ".amc", "walk"));
  }
  for (const char* run : {"35_17", "35_18"}) {
    files.push_back(File("data/cmu/35.asf", std::string("data/cmu/") + run + ".amc", "run"));
  }
  ClipFile bend = File("data/cmu/13.asf", "data/cmu/13_29.amc", "bend");
  bend.first_frame = 1921;
  bend.last_frame = 2700;
  files.push_back(bend);
  return files;
}

class DatasetTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    absl::StatusOr<ClipLibrary> lib = LoadClipSources(Clips());
    ASSERT_TRUE(lib.ok()) << lib.status();
    library_ = new ClipLibrary(*std::move(lib));
  }
  static ClipLibrary* library_;
};
ClipLibrary* DatasetTest::library_ = nullptr;

TEST_F(DatasetTest, LibraryOwnsClipsAndNamesRanges) {
  const std::vector<ClipSource>& s = library_->sources();
  ASSERT_EQ(s.size(), 6u);
  EXPECT_EQ(s[0].name, "35_01");
  EXPECT_EQ(s[5].name, "13_29[1921:2700]");
  EXPECT_EQ(s[5].first_frame, 1920);
  EXPECT_EQ(s[5].end_frame, 2700);
  EXPECT_EQ(s[0].skeleton, s[4].skeleton);  // one parse per ASF path
  EXPECT_NE(s[0].skeleton, s[5].skeleton);
  EXPECT_EQ(s[0].motion->num_frames(), 358);
}

TEST_F(DatasetTest, ShapesRatesAndLabels) {
  absl::StatusOr<Dataset> d = BuildDataset(library_->sources(), DatasetOptions{});
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->layout.num_features(), 63);
  EXPECT_EQ(d->layout.part_features[0].size(), 25u);
  EXPECT_EQ(d->labels, (std::vector<std::string>{"walk", "run", "bend"}));
  ASSERT_EQ(d->clips.size(), 6u);
  int total = 0;
  for (size_t c = 0; c < d->clips.size(); ++c) {
    const ClipSource& s = library_->sources()[c];
    const int n120 = s.end_frame - s.first_frame;
    EXPECT_EQ(d->clips[c].features.rows(), (n120 + 2) / 3) << s.name;
    EXPECT_EQ(d->clips[c].features.cols(), 63);
    EXPECT_EQ(d->labels[d->clips[c].label_index], s.label);
    total += (n120 + 2) / 3;
  }
  EXPECT_EQ(d->clips[5].features.rows(), 260);  // 780 frames at 120 fps
  EXPECT_EQ(d->num_frames(), total);
}

TEST_F(DatasetTest, PaperModeHas59ChannelsIn21_12_12_7_7) {
  DatasetOptions options;
  options.root_motion = false;
  absl::StatusOr<Dataset> d = BuildDataset(library_->sources(), options);
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->layout.num_features(), 59);
  const size_t expected[] = {21, 12, 12, 7, 7};
  for (int p = 0; p < kNumBodyParts; ++p) {
    EXPECT_EQ(d->layout.part_features[p].size(), expected[p]);
  }
}

TEST_F(DatasetTest, FeaturesAreStandardised) {
  absl::StatusOr<Dataset> d = BuildDataset(library_->sources(), DatasetOptions{});
  ASSERT_TRUE(d.ok());
  const int dims = d->layout.num_features();
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(dims), sq = Eigen::VectorXd::Zero(dims);
  for (const Clip& c : d->clips) {
    sum += c.features.cast<double>().colwise().sum().transpose();
    sq += c.features.cast<double>().array().square().colwise().sum().matrix().transpose();
  }
  const double n = d->num_frames();
  int floored = 0;
  for (int i = 0; i < dims; ++i) {
    EXPECT_NEAR(sum[i] / n, 0.0, 1e-4) << d->layout.feature_names[i];
    const double var = sq[i] / n - std::pow(sum[i] / n, 2);
    if (d->normalizer.stddev[i] == 0.5f) {
      ++floored;
      EXPECT_LE(var, 1.0 + 1e-3) << d->layout.feature_names[i];
    } else {
      EXPECT_NEAR(var, 1.0, 1e-3) << d->layout.feature_names[i];
    }
    EXPECT_GE(d->normalizer.stddev[i], 0.5f);
  }
  EXPECT_GT(floored, 0);         // the finger/clavicle channels are near-constant in CMU data
  EXPECT_LT(floored, dims / 2);  // but most channels move
  // Destandardize undoes Standardize.
  FeatureMatrix rows = d->clips[0].features;
  d->normalizer.Destandardize(&rows);
  FeatureMatrix again = rows;
  d->normalizer.Standardize(&again);
  EXPECT_LT((again - d->clips[0].features).cwiseAbs().maxCoeff(), 1e-4);
}

TEST_F(DatasetTest, NoTrainingWindowCrossesClips) {
  absl::StatusOr<Dataset> d = BuildDataset(library_->sources(), DatasetOptions{});
  ASSERT_TRUE(d.ok());
  const int order = 3;
  const std::vector<FrameRef> windows = TrainingWindows(*d, order);
  size_t expected = 0;
  for (const Clip& c : d->clips) expected += std::max<int>(0, c.features.rows() - order);
  EXPECT_EQ(windows.size(), expected);
  for (const FrameRef& w : windows) {
    ASSERT_GE(w.frame - order, 0);
    ASSERT_LT(w.frame, d->clips[w.clip].features.rows());
  }
}

TEST_F(DatasetTest, BadSourcesAreErrors) {
  std::vector<ClipSource> s = library_->sources();
  s[1].label = "";
  EXPECT_THAT(std::string(BuildDataset(s, {}).status().message()), HasSubstr("empty label"));
  s = library_->sources();
  s[1].end_frame = 100000;
  EXPECT_THAT(std::string(BuildDataset(s, {}).status().message()), HasSubstr("clip '35_02'"));
  DatasetOptions odd;
  odd.fps = 50;
  EXPECT_FALSE(BuildDataset(library_->sources(), odd).ok());
  EXPECT_FALSE(BuildDataset({}, {}).ok());
  ClipFile bad = File("data/cmu/35.asf", "data/cmu/35_01.amc", "walk");
  bad.last_frame = 400;
  absl::StatusOr<ClipLibrary> lib = LoadClipSources({bad});
  ASSERT_FALSE(lib.ok());
  EXPECT_THAT(std::string(lib.status().message()), HasSubstr("outside its 1..358"));
  ClipFile missing = File("data/cmu/35.asf", "data/cmu/nope.amc", "walk");
  EXPECT_FALSE(LoadClipSources({missing}).ok());
}

}  // namespace
}  // namespace tdbn::data
