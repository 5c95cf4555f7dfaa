#include "core/util/file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstring>
#include <optional>
#include <random>

#include "absl/strings/str_cat.h"

namespace tdbn::util {
namespace {

absl::Status ErrnoStatus(int err, absl::string_view what, const std::string& path) {
  std::string msg = absl::StrCat(what, " ", path, ": ", std::strerror(err));
  switch (err) {
    case ENOENT:
      return absl::NotFoundError(msg);
    case EACCES:
    case EPERM:
    case EROFS:
      return absl::PermissionDeniedError(msg);
    case ENOSPC:
    case EDQUOT:
      return absl::ResourceExhaustedError(msg);
    default:
      return absl::InternalError(msg);
  }
}

class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() { Close(); }
  int get() const { return fd_; }
  int Close() {
    int rc = 0;
    if (fd_ >= 0) rc = ::close(fd_);
    fd_ = -1;
    return rc;
  }

 private:
  int fd_;
};

}  // namespace

absl::StatusOr<std::string> ReadFile(const std::string& path, int64_t max_bytes) {
  Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.get() < 0) return ErrnoStatus(errno, "cannot open", path);
  struct stat st;
  if (::fstat(fd.get(), &st) != 0) return ErrnoStatus(errno, "cannot stat", path);
  if (!S_ISREG(st.st_mode))
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a regular file"));
  if (st.st_size > max_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": ", st.st_size, " bytes is over the limit of ", max_bytes));
  }
  std::string out;
  out.resize(static_cast<size_t>(st.st_size));
  size_t done = 0;
  while (done < out.size()) {
    ssize_t n = ::read(fd.get(), out.data() + done, out.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return ErrnoStatus(errno, "cannot read", path);
    if (n == 0) break;  // shrank while reading
    done += static_cast<size_t>(n);
  }
  out.resize(done);
  return out;
}

namespace {

constexpr int kMaxSymlinks = 40;  // as Linux's path resolution (ELOOP)

// The file a write to `path` should replace: `path` itself, or the final target when it is a
// symbolic link, so that the link keeps pointing at a file that is up to date instead of being
// replaced by a regular file. The target need not exist (a dangling link creates it).
absl::StatusOr<std::string> ResolveSymlinks(const std::string& path) {
  std::string current = path;
  for (int i = 0; i < kMaxSymlinks; ++i) {
    struct stat st;
    if (::lstat(current.c_str(), &st) != 0) {
      if (errno == ENOENT) return current;
      return ErrnoStatus(errno, "cannot stat", current);
    }
    if (!S_ISLNK(st.st_mode)) return current;
    std::string target(PATH_MAX, '\0');
    const ssize_t n = ::readlink(current.c_str(), target.data(), target.size());
    if (n < 0) return ErrnoStatus(errno, "cannot read link", current);
    if (static_cast<size_t>(n) >= target.size()) {
      return ErrnoStatus(ENAMETOOLONG, "cannot read link", current);
    }
    target.resize(static_cast<size_t>(n));
    if (target.empty() || target[0] != '/') {
      // Relative to the directory holding the link.
      const size_t slash = current.rfind('/');
      if (slash != std::string::npos) target = absl::StrCat(current.substr(0, slash + 1), target);
    }
    current = std::move(target);
  }
  return ErrnoStatus(ELOOP, "cannot resolve", path);
}

}  // namespace

// Errors name `path` as the caller gave it: the temporary's name means nothing to a user.
absl::Status WriteFileAtomically(const std::string& path, std::string_view contents) {
  absl::StatusOr<std::string> resolved = ResolveSymlinks(path);
  if (!resolved.ok()) return resolved.status();
  const std::string& dest = *resolved;
  const std::string name = dest == path ? path : absl::StrCat(path, " (a link to ", dest, ")");
  // An existing file keeps its permission bits (a 0600 file stays private).
  std::optional<mode_t> mode;
  struct stat st;
  if (::stat(dest.c_str(), &st) == 0 && S_ISREG(st.st_mode)) mode = st.st_mode & 07777;

  std::random_device rd;
  std::string tmp = absl::StrCat(dest, ".tmp.", ::getpid(), ".", rd());
  Fd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644));
  if (fd.get() < 0) return ErrnoStatus(errno, "cannot create", name);
  auto fail = [&](int err, absl::string_view what) {
    fd.Close();
    ::unlink(tmp.c_str());
    return ErrnoStatus(err, what, name);
  };
  if (mode && ::fchmod(fd.get(), *mode) != 0) return fail(errno, "cannot set the mode of");
  size_t done = 0;
  while (done < contents.size()) {
    ssize_t n = ::write(fd.get(), contents.data() + done, contents.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return fail(errno, "cannot write");
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd.get()) != 0) return fail(errno, "cannot sync");
  if (fd.Close() != 0) return fail(errno, "cannot close");
  if (::rename(tmp.c_str(), dest.c_str()) != 0) {
    int err = errno;
    ::unlink(tmp.c_str());
    return ErrnoStatus(err, "cannot rename onto", name);
  }
  return absl::OkStatus();
}

}  // namespace tdbn::util
