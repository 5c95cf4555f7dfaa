// Parsing the shipped CMU clips and building the 40 fps training set (subjects 35 and 13: every
// walk/run of 35 plus the two toe-touch segments of 13): must take well under a second.
// Run from the repository root (reads data/cmu/).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "core/data/clip_library.h"
#include "core/data/dataset.h"
#include "core/mocap/amc.h"
#include "core/mocap/asf.h"
#include "core/mocap/bvh.h"
#include "core/mocap/fk.h"
#include "core/util/file.h"

namespace tdbn {
namespace {

std::vector<data::ClipFile> TrainingClips() {
  std::vector<data::ClipFile> files;
  for (const auto& entry : std::filesystem::directory_iterator("data/cmu")) {
    const std::string stem = entry.path().stem().string();
    if (entry.path().extension() != ".amc" || stem.rfind("35_", 0) != 0) continue;
    const int trial = std::stoi(stem.substr(3));
    data::ClipFile f;
    f.skeleton_path = "data/cmu/35.asf";
    f.motion_path = entry.path().string();
    f.label = trial >= 17 && trial <= 26 ? "run" : "walk";
    files.push_back(f);
  }
  std::sort(files.begin(), files.end(),
            [](const auto& a, const auto& b) { return a.motion_path < b.motion_path; });
  for (auto [amc, first, last] :
       {std::tuple{"13_29", 1921, 2700}, std::tuple{"13_31", 985, 1392}}) {
    data::ClipFile f;
    f.skeleton_path = "data/cmu/13.asf";
    f.motion_path = std::string("data/cmu/") + amc + ".amc";
    f.label = "bend";
    f.first_frame = first;
    f.last_frame = last;
    files.push_back(f);
  }
  return files;
}

void BM_LoadAndBuildDataset(benchmark::State& state) {
  const std::vector<data::ClipFile> files = TrainingClips();
  int frames = 0;
  for (auto _ : state) {
    absl::StatusOr<data::ClipLibrary> library = data::LoadClipSources(files);
    if (!library.ok()) {
      state.SkipWithError(std::string(library.status().message()).c_str());
      return;
    }
    absl::StatusOr<data::Dataset> dataset =
        data::BuildDataset(library->sources(), data::DatasetOptions{});
    if (!dataset.ok()) {
      state.SkipWithError(std::string(dataset.status().message()).c_str());
      return;
    }
    frames = dataset->num_frames();
    benchmark::DoNotOptimize(dataset->clips.data());
  }
  state.counters["clips"] = static_cast<double>(files.size());
  state.counters["frames_40fps"] = frames;
}
BENCHMARK(BM_LoadAndBuildDataset)->Unit(benchmark::kMillisecond);

void BM_ParseAmc13_29(benchmark::State& state) {
  absl::StatusOr<mocap::Skeleton> skeleton = mocap::ReadAsfFile("data/cmu/13.asf");
  absl::StatusOr<std::string> text = util::ReadFile("data/cmu/13_29.amc");
  if (!skeleton.ok() || !text.ok()) {
    state.SkipWithError("data/cmu not found: run from the repository root");
    return;
  }
  for (auto _ : state) {
    absl::StatusOr<mocap::Motion> m = mocap::ParseAmc(*text, *skeleton, "13_29.amc");
    benchmark::DoNotOptimize(m->frames.data());
  }
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(text->size()));
}
BENCHMARK(BM_ParseAmc13_29)->Unit(benchmark::kMillisecond);

void BM_ForwardKinematicsFrame(benchmark::State& state) {
  absl::StatusOr<mocap::Skeleton> skeleton = mocap::ReadAsfFile("data/cmu/35.asf");
  if (!skeleton.ok()) {
    state.SkipWithError("data/cmu not found: run from the repository root");
    return;
  }
  absl::StatusOr<mocap::Motion> m = mocap::ReadAmcFile("data/cmu/35_01.amc", *skeleton);
  mocap::Kinematics fk(*skeleton);
  mocap::Pose pose;
  int f = 0;
  for (auto _ : state) {
    fk.Compute(m->frames.row(f).data(), &pose);
    benchmark::DoNotOptimize(pose.end.data());
    f = (f + 1) % m->num_frames();
  }
}
BENCHMARK(BM_ForwardKinematicsFrame);

void BM_WriteBvh35_01(benchmark::State& state) {
  absl::StatusOr<mocap::Skeleton> skeleton = mocap::ReadAsfFile("data/cmu/35.asf");
  if (!skeleton.ok()) {
    state.SkipWithError("data/cmu not found: run from the repository root");
    return;
  }
  absl::StatusOr<mocap::Motion> m = mocap::ReadAmcFile("data/cmu/35_01.amc", *skeleton);
  for (auto _ : state) {
    absl::StatusOr<std::string> text = mocap::FormatBvh(*skeleton, *m);
    if (!text.ok()) {
      state.SkipWithError(std::string(text.status().message()).c_str());
      return;
    }
    benchmark::DoNotOptimize(text->data());
  }
}
BENCHMARK(BM_WriteBvh35_01)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace tdbn

BENCHMARK_MAIN();
