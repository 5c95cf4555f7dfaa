// The models a server hosts, by name (a .tdbn file's stem). Loaded once at start, read-only after.
#ifndef TDBN_SERVER_MODEL_REPOSITORY_H_
#define TDBN_SERVER_MODEL_REPOSITORY_H_

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/model/model.h"

namespace tdbn::server {

// OK iff `name` is a plain model name: 1..128 chars of [A-Za-z0-9_.-], not starting with '.', so
// that no name can ever resolve outside the models directory.
absl::Status ValidateModelName(absl::string_view name);

class ModelRepository {
 public:
  using Loader = std::function<absl::StatusOr<model::Model>(const std::string& path)>;

  // Adds a model (Validate()d). INVALID_ARGUMENT for a bad name or model, ALREADY_EXISTS.
  absl::Status Add(const std::string& name, std::shared_ptr<const model::Model> model);
  // Loads every regular `*.tdbn` file in `dir` with `loader`; a bad file is reported in `errors`
  // ("path: message") and skipped. NOT_FOUND if `dir` is not a readable directory.
  absl::Status LoadDirectory(const std::string& dir, const Loader& loader,
                             std::vector<std::string>* errors);

  // NOT_FOUND (naming the model) if absent; INVALID_ARGUMENT for a malformed name.
  absl::StatusOr<std::shared_ptr<const model::Model>> Get(absl::string_view name) const;
  std::vector<std::string> Names() const;  // sorted
  int size() const { return static_cast<int>(models_.size()); }

 private:
  std::map<std::string, std::shared_ptr<const model::Model>, std::less<>> models_;
};

}  // namespace tdbn::server

#endif  // TDBN_SERVER_MODEL_REPOSITORY_H_
