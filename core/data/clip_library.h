// Loading the clips a recipe names from ASF/AMC files: owns the skeletons and motions that
// ClipSource points to, so BuildDataset can run on them directly.
#ifndef TDBN_CORE_DATA_CLIP_LIBRARY_H_
#define TDBN_CORE_DATA_CLIP_LIBRARY_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/mocap/motion.h"
#include "core/mocap/skeleton.h"

namespace tdbn::data {

// One clip to load. Frame numbers as in the AMC file: 1-based, both ends inclusive, at the capture
// rate (e.g. 13_29 frames 1921..2700); 0 = from the start / to the end.
struct ClipFile {
  std::string skeleton_path;  // ASF
  std::string motion_path;    // AMC
  std::string label;          // "walk", "run", "bend", ...
  std::string name;           // default: motion file stem, plus "[first:last]" with a range
  int first_frame = 0;
  int last_frame = 0;
  double capture_fps = 120.0;
};

// Owns every skeleton (each distinct path parsed once) and motion; sources() point into it and
// stay valid while the library lives (moving the library keeps them valid).
class ClipLibrary {
 public:
  ClipLibrary() = default;
  ClipLibrary(ClipLibrary&&) = default;
  ClipLibrary& operator=(ClipLibrary&&) = default;
  ClipLibrary(const ClipLibrary&) = delete;
  ClipLibrary& operator=(const ClipLibrary&) = delete;

  const std::vector<ClipSource>& sources() const { return sources_; }
  // The skeleton of the first clip: the one BuildDataset derives the layout from.
  const mocap::Skeleton& skeleton() const { return *skeletons_.front(); }

 private:
  friend absl::StatusOr<ClipLibrary> LoadClipSources(const std::vector<ClipFile>& files);
  std::vector<std::unique_ptr<mocap::Skeleton>> skeletons_;
  std::vector<std::string> skeleton_paths_;
  std::vector<std::unique_ptr<mocap::Motion>> motions_;
  std::vector<ClipSource> sources_;
};

// Reads every file (errors carry "file:line:" from the parsers) and checks each frame range.
absl::StatusOr<ClipLibrary> LoadClipSources(const std::vector<ClipFile>& files);

// "name" of a clip as ClipFile documents it: "13_29[1921:2700]".
std::string DefaultClipName(const ClipFile& file);

}  // namespace tdbn::data

#endif  // TDBN_CORE_DATA_CLIP_LIBRARY_H_
