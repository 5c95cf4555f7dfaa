#include "server/model_repository.h"

#include <algorithm>
#include <filesystem>
#include <system_error>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"

namespace tdbn::server {

absl::Status ValidateModelName(absl::string_view name) {
  if (name.empty() || name.size() > 128) {
    return absl::InvalidArgumentError("model: name must be 1..128 characters");
  }
  if (name.front() == '.') {
    return absl::InvalidArgumentError(absl::StrCat("model: name \"", name, "\" starts with '.'"));
  }
  for (char c : name) {
    if (!absl::ascii_isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-' && c != '.') {
      return absl::InvalidArgumentError(
          absl::StrCat("model: name \"", absl::CHexEscape(name),
                       "\" may only contain letters, digits, '_', '-' and '.'"));
    }
  }
  if (name.find("..") != absl::string_view::npos) {
    return absl::InvalidArgumentError(absl::StrCat("model: name \"", name, "\" contains '..'"));
  }
  return absl::OkStatus();
}

absl::Status ModelRepository::Add(const std::string& name,
                                  std::shared_ptr<const model::Model> model) {
  if (absl::Status s = ValidateModelName(name); !s.ok()) return s;
  if (model == nullptr) return absl::InvalidArgumentError("null model");
  if (absl::Status s = model->Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("model ", name, ": ", s.message()));
  }
  if (!models_.emplace(name, std::move(model)).second) {
    return absl::AlreadyExistsError(absl::StrCat("model ", name, " is already loaded"));
  }
  return absl::OkStatus();
}

absl::Status ModelRepository::LoadDirectory(const std::string& dir, const Loader& loader,
                                            std::vector<std::string>* errors) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return absl::NotFoundError(absl::StrCat("models directory ", dir, " is not a directory"));
  }
  std::vector<fs::path> files;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    // Symlinks are followed only to regular files; the name we serve is the link's stem.
    if (it->path().extension() == ".tdbn" && it->is_regular_file(ec)) files.push_back(it->path());
  }
  if (ec) return absl::NotFoundError(absl::StrCat("cannot list ", dir, ": ", ec.message()));
  std::sort(files.begin(), files.end());
  for (const fs::path& path : files) {
    const std::string name = path.stem().string();
    if (absl::Status s = ValidateModelName(name); !s.ok()) {
      errors->push_back(absl::StrCat(path.string(), ": ", s.message()));
      continue;
    }
    absl::StatusOr<model::Model> m = loader(path.string());
    if (!m.ok()) {
      errors->push_back(absl::StrCat(path.string(), ": ", m.status().message()));
      continue;
    }
    m->name = name;
    if (absl::Status s = Add(name, std::make_shared<const model::Model>(*std::move(m))); !s.ok()) {
      errors->push_back(absl::StrCat(path.string(), ": ", s.message()));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::shared_ptr<const model::Model>> ModelRepository::Get(
    absl::string_view name) const {
  if (absl::Status s = ValidateModelName(name); !s.ok()) return s;
  auto it = models_.find(name);
  if (it == models_.end())
    return absl::NotFoundError(absl::StrCat("model \"", name, "\" not found"));
  return it->second;
}

std::vector<std::string> ModelRepository::Names() const {
  std::vector<std::string> out;
  for (const auto& [name, m] : models_) out.push_back(name);
  return out;
}

}  // namespace tdbn::server
