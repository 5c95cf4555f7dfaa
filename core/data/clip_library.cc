#include "core/data/clip_library.h"

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "core/mocap/amc.h"
#include "core/mocap/asf.h"

namespace tdbn::data {

std::string DefaultClipName(const ClipFile& file) {
  if (!file.name.empty()) return file.name;
  std::string name = std::filesystem::path(file.motion_path).stem().string();
  if (file.first_frame > 0 || file.last_frame > 0) {
    absl::StrAppend(&name, "[", file.first_frame > 0 ? file.first_frame : 1, ":",
                    file.last_frame > 0 ? absl::StrCat(file.last_frame) : std::string("end"), "]");
  }
  return name;
}

absl::StatusOr<ClipLibrary> LoadClipSources(const std::vector<ClipFile>& files) {
  if (files.empty()) return absl::InvalidArgumentError("no clips to load");
  ClipLibrary library;
  for (const ClipFile& file : files) {
    const mocap::Skeleton* skeleton = nullptr;
    for (size_t i = 0; i < library.skeleton_paths_.size(); ++i) {
      if (library.skeleton_paths_[i] == file.skeleton_path) skeleton = library.skeletons_[i].get();
    }
    if (skeleton == nullptr) {
      absl::StatusOr<mocap::Skeleton> parsed = mocap::ReadAsfFile(file.skeleton_path);
      if (!parsed.ok()) return parsed.status();
      library.skeletons_.push_back(std::make_unique<mocap::Skeleton>(*std::move(parsed)));
      library.skeleton_paths_.push_back(file.skeleton_path);
      skeleton = library.skeletons_.back().get();
    }
    absl::StatusOr<mocap::Motion> motion =
        mocap::ReadAmcFile(file.motion_path, *skeleton, file.capture_fps);
    if (!motion.ok()) return motion.status();
    const int n = motion->num_frames();
    const int first = file.first_frame > 0 ? file.first_frame : 1;
    const int last = file.last_frame > 0 ? file.last_frame : n;
    if (first > last || last > n || file.first_frame < 0 || file.last_frame < 0) {
      return absl::InvalidArgumentError(absl::StrCat(file.motion_path, ": frames ", first, "..",
                                                     last, " are outside its 1..", n));
    }
    library.motions_.push_back(std::make_unique<mocap::Motion>(*std::move(motion)));
    ClipSource source;
    source.name = DefaultClipName(file);
    source.label = file.label;
    source.skeleton = skeleton;
    source.motion = library.motions_.back().get();
    source.first_frame = first - 1;
    source.end_frame = last;
    library.sources_.push_back(std::move(source));
  }
  return library;
}

}  // namespace tdbn::data
