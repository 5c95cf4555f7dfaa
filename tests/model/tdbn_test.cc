// The TDBN training pipeline on synthetic periodic gaits: control patterns from labels, the
// trained model's shapes and records, and regeneration of each gait's period under its control.
#include "core/model/tdbn.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <vector>

#include "core/model/generator.h"
#include "gmock/gmock.h"
#include "tests/model/synthetic.h"

namespace tdbn::model {
namespace {

using testing::DominantPeriod;
using ::testing::HasSubstr;
using testing::PeriodicDataset;
using testing::SmallConfig;

TEST(TdbnTest, ControlPatternsFromLabels) {
  TrainingConfig config;
  std::vector<ControlDef> one = MakeControls({"walk"}, config);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0].pattern.size(), 0);
  std::vector<ControlDef> two = MakeControls({"walk", "run"}, config);
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0].pattern, VectorF::Zero(20));
  EXPECT_EQ(two[1].pattern, VectorF::Ones(20));
  std::vector<ControlDef> three = MakeControls({"walk", "run", "bend"}, config);
  ASSERT_EQ(three.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(three[i].pattern.size(), 30);
    EXPECT_EQ(three[i].pattern.sum(), 10);
    EXPECT_EQ(three[i].pattern.segment(10 * i, 10), VectorF::Ones(10));
  }
}

TEST(TdbnTest, TrainsAValidModelAndReportsProgress) {
  const data::Dataset dataset = PeriodicDataset({20, 12});
  std::vector<TrainingProgress> reports;
  absl::StatusOr<Model> model =
      TrainTdbn(dataset, SmallConfig(60), [&](const TrainingProgress& p) { reports.push_back(p); });
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_TRUE(model->Validate().ok()) << model->Validate();
  EXPECT_EQ(model->code_size(), 50) << "5 parts x 10 hidden";
  EXPECT_EQ(model->crbm.num_control, 8);
  EXPECT_EQ(model->seed_clips.size(), dataset.clips.size());
  EXPECT_EQ(model->hyper_parameters.at("crbm.learning_rate"), "0.05");
  ASSERT_EQ(reports.size(), 6u * 60u);
  // Every layer's reconstruction error falls.
  for (int stage = 0; stage < 6; ++stage) {
    const TrainingProgress& first = reports[stage * 60];
    const TrainingProgress& last = reports[stage * 60 + 59];
    EXPECT_EQ(first.stage_index, stage);
    EXPECT_LT(last.epoch.reconstruction_error, first.epoch.reconstruction_error) << last.stage;
  }
}

// One gait and no control units (the paper's first experiment): free-running generation from
// real seed codes keeps the training period. (Two synthetic gaits that differ only by the control
// units' constant bias are a harder problem; the CRBM test covers control-selected cycles.)
TEST(TdbnTest, RegeneratesTheTrainingPeriod) {
  const data::Dataset dataset = PeriodicDataset({20});
  TrainingConfig config = SmallConfig(150);
  config.crbm.epochs = 300;
  absl::StatusOr<Model> trained = TrainTdbn(dataset, config);
  ASSERT_TRUE(trained.ok()) << trained.status();
  EXPECT_EQ(trained->crbm.num_control, 0);
  auto model = std::make_shared<const Model>(*std::move(trained));
  GeneratorOptions options;
  options.start_frame = 10;
  absl::StatusOr<Generator> g = Generator::Create(model, options);
  ASSERT_TRUE(g.ok()) << g.status();
  const VectorF control = *ControlPattern(*model, Named("walk"));
  std::vector<float> leg;
  Frame frame;
  for (int t = 0; t < 240; ++t) {
    ASSERT_TRUE(g->Step(control, &frame).ok());
    if (t >= 40) leg.push_back(frame.joint_angles_deg[12]);
  }
  EXPECT_NEAR(DominantPeriod(leg, 50), 20, 1);
  // And it keeps moving: the joint swings over most of the training range (about ±1.2).
  const auto [lo, hi] = std::minmax_element(leg.begin(), leg.end());
  EXPECT_GT(*hi - *lo, 1.2f);
}

// The least-squares readout is the best affine decoder of the training frames from their codes,
// so it reconstructs them at least as well as the RBM's own (tied) mean, which is one such map;
// everything else in the model is trained identically.
TEST(TdbnTest, LeastSquaresDecoderReconstructsTheTrainingFramesBetter) {
  const data::Dataset dataset = PeriodicDataset({20, 12});
  TrainingConfig config = SmallConfig(60);
  absl::StatusOr<Model> tied = TrainTdbn(dataset, config);
  config.part_decoder = PartDecoder::kLeastSquares;
  absl::StatusOr<Model> refit = TrainTdbn(dataset, config);
  ASSERT_TRUE(tied.ok() && refit.ok());
  EXPECT_EQ(refit->hyper_parameters.at("part_decoder"), "least_squares");
  EXPECT_EQ(tied->hyper_parameters.at("part_decoder"), "tied");
  double tied_error = 0, refit_error = 0;
  for (int p = 0; p < data::kNumBodyParts; ++p) {
    EXPECT_TRUE(tied->decoders[p].tied());
    ASSERT_FALSE(refit->decoders[p].tied()) << p;
    EXPECT_EQ(refit->parts[p].w, tied->parts[p].w) << "the RBMs themselves are unchanged";
  }
  EXPECT_EQ(refit->crbm.w, tied->crbm.w);
  for (const data::Clip& clip : dataset.clips) {
    const MatrixF codes = EncodeFrames(*refit, clip.features);
    for (const Model* m : {&*tied, &*refit}) {
      double error = 0;
      for (int p = 0, offset = 0; p < data::kNumBodyParts; ++p) {
        const auto& index = m->layout.part_features[p];
        const MatrixF w = m->decoder_w(p);
        const MatrixF decoded =
            (w * codes.middleRows(offset, w.cols())).colwise() + m->decoder_b(p);
        for (size_t i = 0; i < index.size(); ++i) {
          error += (decoded.row(i).transpose().cast<double>() -
                    clip.features.col(index[i]).cast<double>())
                       .squaredNorm();
        }
        offset += static_cast<int>(w.cols());
      }
      (m == &*tied ? tied_error : refit_error) += error;
    }
  }
  EXPECT_LT(refit_error, tied_error);
  std::printf("training-frame squared error: tied %.1f, least squares %.1f\n", tied_error,
              refit_error);
}

TEST(TdbnTest, RejectsBadDatasets) {
  data::Dataset empty;
  EXPECT_EQ(TrainTdbn(empty, SmallConfig(1)).status().code(), absl::StatusCode::kInvalidArgument);
  data::Dataset nan = PeriodicDataset({20});
  nan.clips[0].features(3, 3) = std::nanf("");
  EXPECT_EQ(TrainTdbn(nan, SmallConfig(1)).status().code(), absl::StatusCode::kInvalidArgument);
  data::Dataset wrong = PeriodicDataset({20});
  wrong.clips[0].features.resize(10, 4);
  EXPECT_EQ(TrainTdbn(wrong, SmallConfig(1)).status().code(), absl::StatusCode::kInvalidArgument);
  data::Dataset label = PeriodicDataset({20});
  label.clips[0].label_index = 5;
  EXPECT_EQ(TrainTdbn(label, SmallConfig(1)).status().code(), absl::StatusCode::kInvalidArgument);
}

// A clip too short to seed generation is refused before the part RBMs train, not by
// Model::Validate after the whole run.
TEST(TdbnTest, RefusesAClipNoLongerThanTheOrderBeforeTraining) {
  data::Dataset dataset = PeriodicDataset({20});
  dataset.clips[1].features.conservativeResize(3, Eigen::NoChange);
  TrainingConfig config = SmallConfig(1);
  ASSERT_EQ(config.order, 3);
  int epochs_run = 0;
  absl::StatusOr<Model> model =
      TrainTdbn(dataset, config, [&](const TrainingProgress&) { ++epochs_run; });
  ASSERT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(model.status().message()), HasSubstr("has 3 frames"));
  EXPECT_THAT(std::string(model.status().message()), HasSubstr("order 3 needs more than 3"));
  EXPECT_EQ(epochs_run, 0);
  config.order = 65;
  EXPECT_EQ(TrainTdbn(PeriodicDataset({100}), config).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace tdbn::model
