#include "tools/train/train_pipeline.h"

#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "core/data/dataset.h"
#include "core/mocap/amc.h"
#include "core/mocap/asf.h"
#include "core/util/file.h"
#include "core/util/sha256.h"

#ifndef TDBN_VERSION
#define TDBN_VERSION "unknown"
#endif

namespace tdbn::train {
namespace {

absl::Status WithContext(const absl::Status& s, const std::string& context) {
  return absl::Status(s.code(), absl::StrCat(context, ": ", s.message()));
}

// Every file read for training, keyed by its base name (the full path on a name clash), so that a
// model records exactly which bytes it learned from.
class HashedFiles {
 public:
  absl::StatusOr<std::string> Read(const std::string& path) {
    absl::StatusOr<std::string> bytes = util::ReadFile(path);
    if (!bytes.ok()) return bytes.status();
    std::string key = std::filesystem::path(path).filename().string();
    const std::string digest = util::Sha256Hex(*bytes);
    auto [it, inserted] = digests_.emplace(key, digest);
    if (!inserted && it->second != digest) digests_.emplace(path, digest);
    return bytes;
  }
  const std::map<std::string, std::string>& digests() const { return digests_; }

 private:
  std::map<std::string, std::string> digests_;
};

int ScaleEpochs(int epochs, double scale) {
  return std::max(1, static_cast<int>(std::lround(epochs * scale)));
}

}  // namespace

absl::Status ApplyOptions(const PipelineOptions& options, io::Recipe* recipe) {
  if (!(options.epochs_scale > 0 && options.epochs_scale <= 1000)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--epochs-scale is ", options.epochs_scale, ", must be in (0, 1000]"));
  }
  if (options.seed) recipe->training.seed = *options.seed;
  for (model::CdOptions* cd : {&recipe->training.part_rbm, &recipe->training.crbm}) {
    cd->epochs = ScaleEpochs(cd->epochs, options.epochs_scale);
    cd->momentum_switch_epoch = std::min(cd->momentum_switch_epoch, std::max(0, cd->epochs - 1));
  }
  return absl::OkStatus();
}

absl::StatusOr<model::Model> TrainFromRecipe(const io::Recipe& recipe,
                                             const PipelineOptions& options,
                                             const model::ProgressCallback& on_progress) {
  HashedFiles files;
  // std::map: stable addresses for the ClipSource pointers.
  std::map<std::string, mocap::Skeleton> skeletons;
  std::map<std::string, mocap::Motion> motions;
  std::vector<data::ClipSource> sources;
  for (const io::RecipeClip& clip : recipe.clips) {
    const std::string context = absl::StrCat("clip ", clip.name);
    auto skeleton = skeletons.find(clip.skeleton_path);
    if (skeleton == skeletons.end()) {
      absl::StatusOr<std::string> text = files.Read(clip.skeleton_path);
      if (!text.ok()) return WithContext(text.status(), context);
      absl::StatusOr<mocap::Skeleton> parsed = mocap::ParseAsf(*text, clip.skeleton_path);
      if (!parsed.ok()) return WithContext(parsed.status(), context);
      skeleton = skeletons.emplace(clip.skeleton_path, *std::move(parsed)).first;
    }
    // One parse per (file, skeleton, capture rate): the rate sets the parsed motion's fps, so
    // two clips of one file at different rates must not share it.
    const std::string motion_key =
        absl::StrCat(clip.motion_path, "\n", clip.skeleton_path, "\n", clip.capture_fps);
    auto motion = motions.find(motion_key);
    if (motion == motions.end()) {
      absl::StatusOr<std::string> text = files.Read(clip.motion_path);
      if (!text.ok()) return WithContext(text.status(), context);
      absl::StatusOr<mocap::Motion> parsed =
          mocap::ParseAmc(*text, skeleton->second, clip.motion_path, clip.capture_fps);
      if (!parsed.ok()) return WithContext(parsed.status(), context);
      motion = motions.emplace(motion_key, *std::move(parsed)).first;
    }
    const int frames = motion->second.num_frames();
    if (clip.end_frame > frames) {
      return absl::InvalidArgumentError(absl::StrCat(context, ": frames end at ", clip.end_frame,
                                                     " but ", clip.motion_path, " has ", frames,
                                                     " frames"));
    }
    data::ClipSource source;
    source.name = clip.name;
    source.label = clip.label;
    source.skeleton = &skeleton->second;
    source.motion = &motion->second;
    source.first_frame = clip.first_frame;
    source.end_frame = clip.end_frame;
    sources.push_back(std::move(source));
  }

  absl::StatusOr<data::Dataset> dataset = data::BuildDataset(sources, recipe.dataset);
  if (!dataset.ok()) return WithContext(dataset.status(), "building the dataset");
  absl::StatusOr<model::Model> trained = model::TrainTdbn(*dataset, recipe.training, on_progress);
  if (!trained.ok()) return WithContext(trained.status(), "training");

  model::Model& m = *trained;
  m.name = recipe.name;
  m.skeleton = *sources.front().skeleton;
  for (auto& [key, value] : io::RecipeHyperParameters(recipe))
    m.hyper_parameters.emplace(key, value);
  m.provenance.data_sha256 = files.digests();
  m.provenance.seed = recipe.training.seed;
  m.provenance.library_version = TDBN_VERSION;
  m.provenance.recipe = recipe.text;
  m.provenance.created_unix_seconds = options.created_unix_seconds;
  return trained;
}

}  // namespace tdbn::train
