#include "core/io/recipe.h"

#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace tdbn::io {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

constexpr char kMinimal[] = R"pb(
  name: "tiny"
  clips { skeleton: "../data/cmu/35.asf" motion: "../data/cmu/35_01.amc" label: "walk" }
  clips {
    skeleton: "../data/cmu/13.asf"
    motion: "../data/cmu/13_29.amc"
    label: "bend"
    frames { first: 1921 last: 2700 }
  }
)pb";

std::string Message(const absl::StatusOr<Recipe>& r) { return std::string(r.status().message()); }

TEST(RecipeTest, MinimalRecipeTakesTheDefaultsAndResolvesAgainstTheRecipeDirectory) {
  absl::StatusOr<Recipe> r = ParseRecipe(kMinimal, "models/tiny.recipe");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->name, "tiny");
  EXPECT_EQ(r->text, kMinimal);
  ASSERT_EQ(r->clips.size(), 2u);
  EXPECT_EQ(r->clips[0].name, "35_01");
  EXPECT_EQ(r->clips[0].label, "walk");
  EXPECT_EQ(r->clips[0].skeleton_path, "data/cmu/35.asf");
  EXPECT_EQ(r->clips[0].motion_path, "data/cmu/35_01.amc");
  EXPECT_EQ(r->clips[0].first_frame, 0);
  EXPECT_EQ(r->clips[0].end_frame, -1);
  EXPECT_EQ(r->clips[1].name, "13_29[1921:2700]");
  EXPECT_EQ(r->clips[1].first_frame, 1920);  // 1-based inclusive -> 0-based
  EXPECT_EQ(r->clips[1].end_frame, 2700);    // inclusive -> exclusive
  EXPECT_EQ(r->clips[1].capture_fps, 120);
  const model::TrainingConfig defaults;
  EXPECT_EQ(r->dataset.fps, 40);
  EXPECT_TRUE(r->dataset.root_motion);
  EXPECT_EQ(r->training.part_hidden, defaults.part_hidden);
  EXPECT_EQ(r->training.order, defaults.order);
  EXPECT_EQ(r->training.part_decoder, model::PartDecoder::kTied);  // the paper's decoding
  EXPECT_EQ(r->feedback_sampling, 0.f);
  EXPECT_EQ(r->control_prior, 0.f);  // the paper's clamped control layer
  EXPECT_EQ(r->training.part_rbm.epochs, defaults.part_rbm.epochs);
  EXPECT_EQ(r->training.crbm.learning_rate, defaults.crbm.learning_rate);
  EXPECT_EQ(r->feedback_noise, 0.05f);
  EXPECT_EQ(r->gibbs_steps, 3);
}

TEST(RecipeTest, EveryFieldIsRead) {
  absl::StatusOr<Recipe> r = ParseRecipe(
      R"pb(
        name: "full"
        fps: 30
        root_motion: false
        stddev_floor: 0.25
        clips { skeleton: "/abs/35.asf" motion: "x.amc" label: "walk" name: "mine" capture_fps: 60 }
        layers { part_hidden: 12 free_hidden: 4 order: 2 part_decoder: PART_DECODER_LEAST_SQUARES }
        control { gait_units: 8 units_per_motion: 3 }
        part_rbm {
          epochs: 7
          learning_rate: 0.5
          initial_momentum: 0.1
          momentum: 0.2
          momentum_switch_epoch: 3
          weight_decay: 0.125
          batch_size: 9
          cd_k: 2
          init_weight_stddev: 0.5
        }
        crbm { epochs: 11 cd_k: 5 past_noise: 0.125 }
        seed: 99
        generation {
          feedback_noise: 0.5
          gibbs_steps: 7
          feedback_sampling: 0.25
          control_prior: 6
          transition_halflife_s: 0.375
        }
      )pb",
      "r.recipe", {.data_root = "/data", .require_files = false});
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->clips[0].skeleton_path, "/abs/35.asf");
  EXPECT_EQ(r->clips[0].motion_path, "/data/x.amc");  // data_root wins over the recipe directory
  EXPECT_EQ(r->clips[0].name, "mine");
  EXPECT_EQ(r->clips[0].capture_fps, 60);
  EXPECT_EQ(r->dataset.fps, 30);
  EXPECT_FALSE(r->dataset.root_motion);
  EXPECT_EQ(r->dataset.stddev_floor, 0.25f);
  EXPECT_EQ(r->training.part_hidden, 12);
  EXPECT_EQ(r->training.num_free_hidden, 4);
  EXPECT_EQ(r->training.order, 2);
  EXPECT_EQ(r->training.part_decoder, model::PartDecoder::kLeastSquares);
  EXPECT_EQ(r->training.gait_control_units, 8);
  EXPECT_EQ(r->training.control_units_per_motion, 3);
  const model::CdOptions& p = r->training.part_rbm;
  EXPECT_EQ(p.epochs, 7);
  EXPECT_EQ(p.learning_rate, 0.5f);
  EXPECT_EQ(p.initial_momentum, 0.1f);
  EXPECT_EQ(p.final_momentum, 0.2f);
  EXPECT_EQ(p.momentum_switch_epoch, 3);
  EXPECT_EQ(p.weight_decay, 0.125f);
  EXPECT_EQ(p.batch_size, 9);
  EXPECT_EQ(p.cd_k, 2);
  EXPECT_EQ(p.init_weight_stddev, 0.5f);
  EXPECT_EQ(r->training.crbm.epochs, 11);
  EXPECT_EQ(r->training.crbm.cd_k, 5);
  EXPECT_EQ(r->training.crbm.past_noise, 0.125f);
  EXPECT_EQ(p.past_noise, 0.f);
  EXPECT_EQ(r->training.crbm.batch_size, model::CdOptions().batch_size);
  EXPECT_EQ(r->training.seed, 99u);
  EXPECT_EQ(r->feedback_noise, 0.5f);
  EXPECT_EQ(r->gibbs_steps, 7);
  EXPECT_EQ(r->feedback_sampling, 0.25f);
  EXPECT_EQ(r->control_prior, 6.f);
  EXPECT_EQ(r->transition_halflife_s, 0.375f);
  const auto h = RecipeHyperParameters(*r);
  EXPECT_EQ(h.at("part_rbm.epochs"), "7");
  EXPECT_EQ(h.at("crbm.cd_k"), "5");
  EXPECT_EQ(h.at("crbm.past_noise"), "0.125");
  EXPECT_EQ(h.count("part_rbm.past_noise"), 0u);
  EXPECT_EQ(h.at("generation.gibbs_steps"), "7");
  EXPECT_EQ(h.at("generation.feedback_sampling"), "0.25");
  EXPECT_EQ(h.at("generation.control_prior"), "6");
  EXPECT_EQ(h.at("generation.transition_halflife_s"), "0.375");
  EXPECT_EQ(h.at("layers.part_decoder"), "least_squares");
  EXPECT_EQ(h.at("root_motion"), "false");
}

struct BadCase {
  const char* name;
  const char* text;
  const char* where;    // expected "file:line[:col]" prefix
  const char* message;  // expected substring
};

class BadRecipeTest : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadRecipeTest, FailsWithLocationAndReason) {
  const BadCase& c = GetParam();
  absl::StatusOr<Recipe> r = ParseRecipe(c.text, "models/bad.recipe");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Message(r), StartsWith(c.where));
  EXPECT_THAT(Message(r), HasSubstr(c.message));
}

#define CLIP \
  "clips { skeleton: \"../data/cmu/35.asf\" motion: \"../data/cmu/35_01.amc\" label: \"walk\" }\n"

INSTANTIATE_TEST_SUITE_P(
    Cases, BadRecipeTest,
    ::testing::Values(
        BadCase{"unknown_field", "name: \"x\"\n" CLIP "epochz: 3\n",
                "models/bad.recipe:3:", "no field named \"epochz\""},
        BadCase{"syntax", "name: \"x\"\nclips {\n", "models/bad.recipe:3:", "Expected"},
        BadCase{"wrong_type", "name: \"x\"\nfps: \"fast\"\n",
                "models/bad.recipe:2:", "Expected double"},
        BadCase{"negative_epochs", "name: \"x\"\n" CLIP "part_rbm {\n  epochs: -5\n}\n",
                "models/bad.recipe:4:3", "part_rbm.epochs is -5"},
        BadCase{"zero_lr", "name: \"x\"\n" CLIP "crbm { learning_rate: 0 }\n",
                "models/bad.recipe:3:", "crbm.learning_rate is 0"},
        BadCase{"nan_lr", "name: \"x\"\n" CLIP "crbm { learning_rate: nan }\n",
                "models/bad.recipe:3:", "crbm.learning_rate is nan"},
        BadCase{"momentum_one", "name: \"x\"\n" CLIP "part_rbm { momentum: 1 }\n",
                "models/bad.recipe:3:", "momentum is 1"},
        BadCase{"zero_batch", "name: \"x\"\n" CLIP "crbm { batch_size: 0 }\n",
                "models/bad.recipe:3:", "batch_size"},
        BadCase{"zero_cd_k", "name: \"x\"\n" CLIP "crbm { cd_k: 0 }\n",
                "models/bad.recipe:3:", "cd_k"},
        BadCase{"past_noise_above_one", "name: \"x\"\n" CLIP "crbm { past_noise: 2 }\n",
                "models/bad.recipe:3:", "crbm.past_noise is 2"},
        BadCase{"past_noise_on_part_rbm", "name: \"x\"\n" CLIP "part_rbm { past_noise: 0.1 }\n",
                "models/bad.recipe:3:", "only the CRBM is conditioned on a past"},
        BadCase{"zero_order", "name: \"x\"\n" CLIP "layers { order: 0 }\n",
                "models/bad.recipe:3:", "layers.order is 0"},
        BadCase{"zero_hidden", "name: \"x\"\n" CLIP "layers { part_hidden: 0 }\n",
                "models/bad.recipe:3:", "part_hidden"},
        BadCase{"negative_noise", "name: \"x\"\n" CLIP "generation { feedback_noise: -1 }\n",
                "models/bad.recipe:3:", "feedback_noise"},
        BadCase{"sampling_above_one",
                "name: \"x\"\n" CLIP "generation { feedback_sampling: 1.5 }\n",
                "models/bad.recipe:3:", "feedback_sampling is 1.5"},
        BadCase{"prior_above_100", "name: \"x\"\n" CLIP "generation { control_prior: 101 }\n",
                "models/bad.recipe:3:", "control_prior is 101"},
        BadCase{"negative_halflife",
                "name: \"x\"\n" CLIP "generation { transition_halflife_s: -0.5 }\n",
                "models/bad.recipe:3:", "transition_halflife_s is -0.5"},
        BadCase{"unknown_decoder", "name: \"x\"\n" CLIP "layers { part_decoder: 7 }\n",
                "models/bad.recipe:3:", "part_decoder"},
        BadCase{"zero_fps", "name: \"x\"\nfps: 0\n" CLIP, "models/bad.recipe:2:", "fps is 0"},
        BadCase{"no_name", CLIP, "models/bad.recipe:", "no name"},
        BadCase{"no_clips", "name: \"x\"\nfps: 40\n", "models/bad.recipe:", "no clips"},
        BadCase{"no_label",
                "name: \"x\"\nclips {\n  skeleton: \"../data/cmu/35.asf\"\n  motion: "
                "\"../data/cmu/35_01.amc\"\n}\n",
                "models/bad.recipe:2:", "no label"},
        BadCase{"missing_file",
                "name: \"x\"\nclips {\n  skeleton: \"../data/cmu/35.asf\"\n  motion: "
                "\"../data/cmu/35_99.amc\"\n  label: \"walk\"\n}\n",
                "models/bad.recipe:4:", "data/cmu/35_99.amc does not exist"},
        BadCase{"frame_zero",
                "name: \"x\"\nclips {\n  skeleton: \"../data/cmu/35.asf\" motion: "
                "\"../data/cmu/35_01.amc\" label: \"walk\"\n  frames { first: 0 last: 10 }\n}\n",
                "models/bad.recipe:4:", "numbered from 1"},
        BadCase{"frames_reversed",
                "name: \"x\"\nclips {\n  skeleton: \"../data/cmu/35.asf\" motion: "
                "\"../data/cmu/35_01.amc\" label: \"walk\"\n  frames { first: 20 last: 10 }\n}\n",
                "models/bad.recipe:4:", "before frames.first"},
        BadCase{"duplicate_clip", "name: \"x\"\n" CLIP CLIP,
                "models/bad.recipe:3:", "two clips are named \"35_01\""},
        BadCase{"slow_capture",
                "name: \"x\"\nclips { skeleton: \"../data/cmu/35.asf\" motion: "
                "\"../data/cmu/35_01.amc\" label: \"walk\" capture_fps: 30 }\n",
                "models/bad.recipe:2:", "below the model's 40 fps"},
        BadCase{"capture_not_a_multiple",
                "name: \"x\"\nclips { skeleton: \"../data/cmu/35.asf\" motion: "
                "\"../data/cmu/35_01.amc\" label: \"walk\"\n  capture_fps: 100 }\n",
                "models/bad.recipe:3:3", "not a whole multiple of the model's 40 fps"},
        BadCase{"order_past_the_trainer", "name: \"x\"\n" CLIP "layers { order: 65 }\n",
                "models/bad.recipe:3:", "layers.order is 65, must be in [1, 64]"},
        BadCase{"part_hidden_past_the_trainer",
                "name: \"x\"\n" CLIP "layers { part_hidden: 5000 }\n",
                "models/bad.recipe:3:", "layers.part_hidden is 5000, must be in [1, 4096]"},
        BadCase{"free_hidden_past_the_trainer",
                "name: \"x\"\n" CLIP "layers { free_hidden: 5000 }\n",
                "models/bad.recipe:3:", "layers.free_hidden is 5000"},
        // 2,500 code units x 22 past frames: 550 MB of A alone, over the file's 512 MiB.
        BadCase{"crbm_too_big_for_a_model_file",
                "name: \"x\"\n" CLIP "layers {\n  part_hidden: 500\n  order: 22\n}\n",
                "models/bad.recipe:5:3", "over the model file's limit"},
        // 4,096 x 5 code units x 64 frames would be ~430 GB: refused, not allocated.
        BadCase{"crbm_far_too_big", "name: \"x\"\n" CLIP "layers { part_hidden: 4096 order: 64 }\n",
                "models/bad.recipe:3:", "make CRBM weights of"},
        BadCase{"label_not_utf8",
                "name: \"x\"\nclips { skeleton: \"../data/cmu/35.asf\" motion: "
                "\"../data/cmu/35_01.amc\"\n  label: \"w\\xffalk\" }\n",
                "models/bad.recipe:3:3", "label is not valid UTF-8"},
        BadCase{"clip_name_not_utf8",
                "name: \"x\"\nclips { skeleton: \"../data/cmu/35.asf\" motion: "
                "\"../data/cmu/35_01.amc\" label: \"walk\"\n  name: \"a\\xc3\" }\n",
                "models/bad.recipe:3:3", "name is not valid UTF-8"},
        BadCase{"name_not_utf8", "name: \"\\xed\\xa0\\x80\"\n" CLIP,
                "models/bad.recipe:1:", "name is not valid UTF-8"}),
    [](const ::testing::TestParamInfo<BadCase>& info) { return std::string(info.param.name); });

TEST(RecipeTest, ReadRecipeFileReportsAMissingRecipe) {
  absl::StatusOr<Recipe> r = ReadRecipeFile("models/no-such.recipe");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kNotFound);
}

// The shipped recipes must parse, with every clip file present, and hold what they promise.
TEST(RecipeTest, ShippedRecipesParse) {
  absl::StatusOr<Recipe> d = ReadRecipeFile("models/default.recipe");
  ASSERT_TRUE(d.ok()) << d.status();
  int walks = 0, runs = 0, bends = 0;
  for (const RecipeClip& c : d->clips) {
    walks += c.label == "walk";
    runs += c.label == "run";
    bends += c.label == "bend";
  }
  EXPECT_EQ(walks, 23);
  EXPECT_EQ(runs, 10);
  // One toe touch, from standing down to its deepest (docs/experiments/TUNING.md).
  EXPECT_EQ(bends, 1);
  EXPECT_EQ(d->training.control_units_per_motion, 30);
  EXPECT_EQ(d->clips.back().name, "13_29[2411:2545]");
  EXPECT_EQ(d->clips.back().first_frame, 2410);
  EXPECT_EQ(d->clips.back().end_frame, 2545);

  absl::StatusOr<Recipe> wr = ReadRecipeFile("models/walk-run.recipe");
  ASSERT_TRUE(wr.ok()) << wr.status();
  EXPECT_EQ(wr->training.gait_control_units, 20);
  EXPECT_EQ(wr->clips.size(), 33u);

  absl::StatusOr<Recipe> w = ReadRecipeFile("models/walk.recipe");
  ASSERT_TRUE(w.ok()) << w.status();
  for (const RecipeClip& c : w->clips) EXPECT_EQ(c.label, "walk");
  EXPECT_FALSE(w->dataset.root_motion);
}

}  // namespace
}  // namespace tdbn::io
