#include "tests/common/test_model.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <optional>
#include <system_error>

#include "core/data/dataset.h"
#include "core/io/model_file.h"
#include "core/mocap/amc.h"
#include "core/mocap/asf.h"
#include "core/model/tdbn.h"

namespace tdbn::testing {
namespace {

template <typename T>
T OrDie(absl::StatusOr<T> v, const char* what) {
  if (!v.ok()) {
    std::fprintf(stderr, "test model: %s: %s\n", what, v.status().ToString().c_str());
    std::abort();
  }
  return *std::move(v);
}

const std::vector<std::pair<std::string, std::string>>& Clips() {
  static const auto* clips = new std::vector<std::pair<std::string, std::string>>{
      {"35_01", "walk"}, {"35_02", "walk"}, {"35_03", "walk"}, {"35_17", "run"},
      {"35_18", "run"},  {"35_19", "run"},  {"35_20", "run"}};
  return *clips;
}

model::Model Train() {
  const mocap::Skeleton skeleton = OrDie(mocap::ReadAsfFile("data/cmu/35.asf"), "35.asf");
  const auto& clips = Clips();
  std::vector<mocap::Motion> motions;
  motions.reserve(clips.size());
  for (const auto& [name, label] : clips) {
    motions.push_back(OrDie(mocap::ReadAmcFile("data/cmu/" + name + ".amc", skeleton), "amc"));
  }
  std::vector<data::ClipSource> sources;
  for (size_t i = 0; i < clips.size(); ++i) {
    data::ClipSource s;
    s.name = clips[i].first;
    s.label = clips[i].second;
    s.skeleton = &skeleton;
    s.motion = &motions[i];
    sources.push_back(s);
  }
  data::DatasetOptions dopts;
  dopts.root_motion = true;
  const data::Dataset dataset = OrDie(data::BuildDataset(sources, dopts), "dataset");
  model::TrainingConfig config;
  config.seed = 7;
  config.part_rbm.epochs = 300;
  config.crbm.epochs = 300;
  model::Model m = OrDie(model::TrainTdbn(dataset, config), "train");
  m.name = "walkrun";
  m.skeleton = skeleton;
  return m;
}

// Training takes ~3 s in a release build but ~40 s under ASan, and every test process needs the
// model: it is cached in the build tree (CTest sets TDBN_BINARY_DIR) and retrained when the code
// that trains it or the data are newer than the cache. Training is deterministic, so processes
// racing to fill the cache write the same bytes (atomically).
std::optional<std::filesystem::path> CachePath() {
  const char* dir = std::getenv("TDBN_BINARY_DIR");
  if (dir == nullptr || *dir == '\0') return std::nullopt;
  return std::filesystem::path(dir) / "test_cache" / "walkrun.tdbn";
}

bool CacheIsFresh(const std::filesystem::path& cache) {
  namespace fs = std::filesystem;
  std::error_code error;
  const fs::file_time_type cached = fs::last_write_time(cache, error);
  if (error) return false;
  const fs::path build = cache.parent_path().parent_path();
  std::vector<fs::path> inputs = {build / "core/model/libtdbn_model.a",
                                  build / "core/data/libtdbn_data.a",
                                  build / "core/mocap/libtdbn_mocap.a",
                                  build / "tests/common/libtdbn_test_support.a", "data/cmu/35.asf"};
  for (const auto& [name, label] : Clips()) inputs.push_back("data/cmu/" + name + ".amc");
  for (const fs::path& input : inputs) {
    const fs::file_time_type t = fs::last_write_time(input, error);
    if (error || t >= cached) return false;
  }
  return true;
}

model::Model CachedOrTrained() {
  const std::optional<std::filesystem::path> cache = CachePath();
  if (cache && CacheIsFresh(*cache)) {
    absl::StatusOr<model::Model> read = io::ReadModelFile(cache->string());
    if (read.ok()) return *std::move(read);
    std::fprintf(stderr, "test model: ignoring the cache: %s\n", read.status().ToString().c_str());
  }
  model::Model m = Train();
  if (cache) {
    std::error_code error;
    std::filesystem::create_directories(cache->parent_path(), error);
    if (absl::Status s = io::WriteModelFile(m, cache->string()); !s.ok()) {
      std::fprintf(stderr, "test model: not cached: %s\n", s.ToString().c_str());
    }
  }
  return m;
}

}  // namespace

std::shared_ptr<const model::Model> WalkRunModel() {
  static std::once_flag once;
  static std::shared_ptr<const model::Model> model;
  std::call_once(once, [] { model = std::make_shared<const model::Model>(CachedOrTrained()); });
  return model;
}

int ChannelIndex(const model::Model& model, const std::string& name) {
  const auto& names = model.layout.feature_names;
  for (int i = 0; i < model.layout.num_joint_channels() && i < static_cast<int>(names.size());
       ++i) {
    if (names[i] == name) return i;
  }
  return -1;
}

double Range(const std::vector<float>& values, int skip) {
  if (static_cast<int>(values.size()) <= skip) return 0;
  const auto [lo, hi] = std::minmax_element(values.begin() + skip, values.end());
  return *hi - *lo;
}

}  // namespace tdbn::testing
