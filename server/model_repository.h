// The models a server hosts, by name (a .tdbn file's stem). Thread-safe: the models directory can
// be read again while the server runs (Reload), and a session keeps the model it was created with.
#ifndef TDBN_SERVER_MODEL_REPOSITORY_H_
#define TDBN_SERVER_MODEL_REPOSITORY_H_

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/model/model.h"
#include "core/util/mutex.h"

namespace tdbn::server {

// OK iff `name` is a plain model name: 1..128 chars of [A-Za-z0-9_.-], not starting with '.', so
// that no name can ever resolve outside the models directory.
absl::Status ValidateModelName(absl::string_view name);

// What a Reload changed, by model name.
struct ReloadReport {
  std::vector<std::string> added, replaced, removed;
  std::vector<std::string> errors;  // "path: message"; those models stay as they were
};

class ModelRepository {
 public:
  using Loader = std::function<absl::StatusOr<model::Model>(const std::string& path)>;

  // Adds a model (Validate()d). INVALID_ARGUMENT for a bad name or model, ALREADY_EXISTS. A model
  // added this way is never touched by Reload.
  absl::Status Add(const std::string& name, std::shared_ptr<const model::Model> model);
  // Loads every regular `*.tdbn` file in `dir` with `loader`; a bad file, and any other `*.tdbn`
  // entry (a directory, a dangling or looping link), is reported in `errors` ("path: message")
  // and skipped. NOT_FOUND if `dir` is not a readable directory. Remembers `dir`
  // and `loader` for Reload.
  absl::Status LoadDirectory(const std::string& dir, const Loader& loader,
                             std::vector<std::string>* errors);
  // Reads that directory again: a new file's model is added, a file whose size or modification
  // time changed is loaded again and its model replaced (sessions created before keep the old
  // one), and a model whose file is gone, or is no longer a regular file (reported), is removed
  // (its sessions stream on). A file that fails to
  // load is reported and its model, if it had one, stays as it was, so that a file caught half
  // copied never takes a model away. FAILED_PRECONDITION if no directory was loaded; NOT_FOUND
  // (nothing changed) if it cannot be listed.
  absl::StatusOr<ReloadReport> Reload();

  // NOT_FOUND (naming the model) if absent; INVALID_ARGUMENT for a malformed name.
  absl::StatusOr<std::shared_ptr<const model::Model>> Get(absl::string_view name) const;
  std::vector<std::string> Names() const;  // sorted
  // Every model with its name, sorted, as of one moment.
  std::vector<std::pair<std::string, std::shared_ptr<const model::Model>>> List() const;
  int size() const;

 private:
  // What a loaded file looked like, to tell whether it changed since.
  struct FileStamp {
    std::uintmax_t size = 0;
    std::filesystem::file_time_type modified;
    bool operator==(const FileStamp&) const = default;
  };
  struct Entry {
    std::shared_ptr<const model::Model> model;
    std::optional<FileStamp> file;  // absent: Add()ed, not from the directory
  };
  static FileStamp StampOf(const std::filesystem::path& path);
  // Loads one file and names the model after it; the error is "path: message".
  absl::StatusOr<std::shared_ptr<const model::Model>> LoadFile(const std::filesystem::path& path,
                                                               const Loader& loader) const;

  Mutex reload_mu_;  // one LoadDirectory or Reload at a time; held while files load
  std::string dir_ ABSL_GUARDED_BY(reload_mu_);
  Loader loader_ ABSL_GUARDED_BY(reload_mu_);
  mutable Mutex mu_;  // the map; held only to read or swap entries, never while loading
  std::map<std::string, Entry, std::less<>> models_ ABSL_GUARDED_BY(mu_);
};

}  // namespace tdbn::server

#endif  // TDBN_SERVER_MODEL_REPOSITORY_H_
