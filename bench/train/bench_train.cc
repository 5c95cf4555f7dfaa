// Training time of the shipped recipes end to end (read and hash the clips, build the dataset,
// train the part RBMs and the CRBM), single-threaded. Target for the default recipe: < 2 min.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <string>

#include "core/io/recipe.h"
#include "tools/train/train_pipeline.h"

namespace {

void TrainRecipe(benchmark::State& state, const std::string& name) {
  const std::string path = std::string(TDBN_SOURCE_DIR) + "/models/" + name + ".recipe";
  absl::StatusOr<tdbn::io::Recipe> recipe = tdbn::io::ReadRecipeFile(path);
  if (!recipe.ok()) {
    state.SkipWithError(std::string(recipe.status().message()).c_str());
    return;
  }
  int frames = 0;
  for (auto _ : state) {
    absl::StatusOr<tdbn::model::Model> model =
        tdbn::train::TrainFromRecipe(*recipe, {}, [](const tdbn::model::TrainingProgress&) {});
    if (!model.ok()) {
      state.SkipWithError(std::string(model.status().message()).c_str());
      return;
    }
    frames = 0;
    for (const auto& clip : model->seed_clips) frames += static_cast<int>(clip.codes.cols());
    benchmark::DoNotOptimize(model->crbm.w.data());
  }
  state.counters["training_frames"] = frames;
}

void BM_TrainDefaultRecipe(benchmark::State& state) { TrainRecipe(state, "default"); }
void BM_TrainWalkRunRecipe(benchmark::State& state) { TrainRecipe(state, "walk-run"); }

BENCHMARK(BM_TrainDefaultRecipe)->Iterations(1)->Unit(benchmark::kSecond)->MeasureProcessCPUTime();
BENCHMARK(BM_TrainWalkRunRecipe)->Iterations(1)->Unit(benchmark::kSecond)->MeasureProcessCPUTime();

}  // namespace

BENCHMARK_MAIN();
