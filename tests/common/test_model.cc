#include "tests/common/test_model.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <mutex>

#include "core/data/dataset.h"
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

std::shared_ptr<const model::Model> Train() {
  const mocap::Skeleton skeleton = OrDie(mocap::ReadAsfFile("data/cmu/35.asf"), "35.asf");
  const std::vector<std::pair<std::string, std::string>> clips = {
      {"35_01", "walk"}, {"35_02", "walk"}, {"35_03", "walk"}, {"35_17", "run"},
      {"35_18", "run"},  {"35_19", "run"},  {"35_20", "run"}};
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
  return std::make_shared<const model::Model>(std::move(m));
}

}  // namespace

std::shared_ptr<const model::Model> WalkRunModel() {
  static std::once_flag once;
  static std::shared_ptr<const model::Model> model;
  std::call_once(once, [] { model = Train(); });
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
