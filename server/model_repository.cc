#include "server/model_repository.h"

#include <algorithm>
#include <filesystem>
#include <system_error>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"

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

namespace {

namespace fs = std::filesystem;

// The regular `*.tdbn` files in `dir` (symlinks followed only to regular files), sorted; every
// other `*.tdbn` entry (a directory, a dangling or looping link, a target that cannot be stat'ed)
// goes to `errors` as "path: reason", sorted: a model file that silently does not load is hard to
// tell from one never copied.
absl::StatusOr<std::vector<fs::path>> ModelFiles(const std::string& dir,
                                                 std::vector<std::string>* errors) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return absl::NotFoundError(absl::StrCat("models directory ", dir, " is not a directory"));
  }
  std::vector<fs::path> files;
  std::vector<std::string> bad;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    // The name we serve is a link's own stem.
    if (it->path().extension() != ".tdbn") continue;
    // Its own error code: the iterator's is overwritten by the next increment.
    std::error_code status_error;
    const fs::file_status status = it->status(status_error);
    if (status_error) {
      bad.push_back(absl::StrCat(it->path().string(), ": ", status_error.message()));
    } else if (fs::is_regular_file(status)) {
      files.push_back(it->path());
    } else {
      bad.push_back(absl::StrCat(it->path().string(), ": not a regular file",
                                 fs::is_directory(status) ? " (a directory)" : ""));
    }
  }
  if (ec) return absl::NotFoundError(absl::StrCat("cannot list ", dir, ": ", ec.message()));
  std::sort(files.begin(), files.end());
  std::sort(bad.begin(), bad.end());
  errors->insert(errors->end(), bad.begin(), bad.end());
  return files;
}

}  // namespace

ModelRepository::FileStamp ModelRepository::StampOf(const fs::path& path) {
  // Callers take it before they read the file, so that a change made while it loads shows at the
  // next Reload; a file that cannot be stat'ed gets a stamp no real file has, for the same reason.
  std::error_code size_error, time_error;
  FileStamp stamp{fs::file_size(path, size_error), fs::last_write_time(path, time_error)};
  return size_error || time_error ? FileStamp{} : stamp;
}

absl::StatusOr<std::shared_ptr<const model::Model>> ModelRepository::LoadFile(
    const fs::path& path, const Loader& loader) const {
  const std::string name = path.stem().string();
  // "path: reason", naming the file once: io::ReadModelFile's errors already start with it, and
  // util::ReadFile's have it inside ("cannot open <path>: <errno text>").
  auto failed = [&](const absl::Status& s) {
    const std::string file = path.string();
    if (absl::StartsWith(s.message(), absl::StrCat(file, ": "))) return s;
    return absl::Status(
        s.code(),
        absl::StrCat(file, ": ", absl::StrReplaceAll(s.message(), {{" " + file + ":", ":"}})));
  };
  if (absl::Status s = ValidateModelName(name); !s.ok()) return failed(s);
  absl::StatusOr<model::Model> m = loader(path.string());
  if (!m.ok()) return failed(m.status());
  m->name = name;
  if (absl::Status s = m->Validate(); !s.ok()) return failed(s);
  return std::make_shared<const model::Model>(*std::move(m));
}

absl::Status ModelRepository::Add(const std::string& name,
                                  std::shared_ptr<const model::Model> model) {
  if (absl::Status s = ValidateModelName(name); !s.ok()) return s;
  if (model == nullptr) return absl::InvalidArgumentError("null model");
  if (absl::Status s = model->Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("model ", name, ": ", s.message()));
  }
  MutexLock reload(&reload_mu_);  // a Reload in flight would swap this entry away
  MutexLock lock(&mu_);
  if (!models_.emplace(name, Entry{std::move(model), std::nullopt}).second) {
    return absl::AlreadyExistsError(absl::StrCat("model ", name, " is already loaded"));
  }
  return absl::OkStatus();
}

absl::Status ModelRepository::LoadDirectory(const std::string& dir, const Loader& loader,
                                            std::vector<std::string>* errors) {
  MutexLock reload(&reload_mu_);
  absl::StatusOr<std::vector<fs::path>> files = ModelFiles(dir, errors);
  if (!files.ok()) return files.status();
  for (const fs::path& path : *files) {
    const FileStamp stamp = StampOf(path);
    absl::StatusOr<std::shared_ptr<const model::Model>> m = LoadFile(path, loader);
    if (!m.ok()) {
      errors->push_back(std::string(m.status().message()));
      continue;
    }
    MutexLock lock(&mu_);
    if (!models_.emplace(path.stem().string(), Entry{*std::move(m), stamp}).second) {
      errors->push_back(
          absl::StrCat(path.string(), ": model ", path.stem().string(), " is already loaded"));
    }
  }
  dir_ = dir;
  loader_ = loader;
  return absl::OkStatus();
}

absl::StatusOr<ReloadReport> ModelRepository::Reload() {
  MutexLock reload(&reload_mu_);
  if (dir_.empty()) return absl::FailedPreconditionError("no models directory was loaded");
  ReloadReport report;
  absl::StatusOr<std::vector<fs::path>> files = ModelFiles(dir_, &report.errors);
  if (!files.ok()) return files.status();
  std::map<std::string, Entry, std::less<>> before;
  {
    MutexLock lock(&mu_);
    before = models_;
  }
  std::map<std::string, Entry, std::less<>> after;
  for (const auto& [name, entry] : before) {
    if (!entry.file) after.emplace(name, entry);  // Add()ed: not the directory's
  }
  for (const fs::path& path : *files) {
    const std::string name = path.stem().string();
    const auto old = before.find(name);
    if (old != before.end() && !old->second.file) {
      report.errors.push_back(absl::StrCat(path.string(), ": model ", name, " is already loaded"));
      continue;
    }
    const bool known = old != before.end();
    const FileStamp stamp = StampOf(path);
    if (known && *old->second.file == stamp) {
      after.emplace(name, old->second);
      continue;
    }
    absl::StatusOr<std::shared_ptr<const model::Model>> m = LoadFile(path, loader_);
    if (!m.ok()) {
      report.errors.push_back(std::string(m.status().message()));
      if (known) after.emplace(name, old->second);
      continue;
    }
    after.emplace(name, Entry{*std::move(m), stamp});
    (known ? report.replaced : report.added).push_back(name);
  }
  for (const auto& [name, entry] : before) {
    if (entry.file && !after.contains(name)) report.removed.push_back(name);
  }
  MutexLock lock(&mu_);
  models_ = std::move(after);
  return report;
}

absl::StatusOr<std::shared_ptr<const model::Model>> ModelRepository::Get(
    absl::string_view name) const {
  if (absl::Status s = ValidateModelName(name); !s.ok()) return s;
  MutexLock lock(&mu_);
  auto it = models_.find(name);
  if (it == models_.end())
    return absl::NotFoundError(absl::StrCat("model \"", name, "\" not found"));
  return it->second.model;
}

std::vector<std::string> ModelRepository::Names() const {
  MutexLock lock(&mu_);
  std::vector<std::string> out;
  for (const auto& [name, entry] : models_) out.push_back(name);
  return out;
}

std::vector<std::pair<std::string, std::shared_ptr<const model::Model>>> ModelRepository::List()
    const {
  MutexLock lock(&mu_);
  std::vector<std::pair<std::string, std::shared_ptr<const model::Model>>> out;
  for (const auto& [name, entry] : models_) out.emplace_back(name, entry.model);
  return out;
}

int ModelRepository::size() const {
  MutexLock lock(&mu_);
  return static_cast<int>(models_.size());
}

}  // namespace tdbn::server
