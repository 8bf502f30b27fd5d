#include "tofgate/fs_util.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

namespace tofgate {

namespace {
// Patient data (issue 16 §7): what tofgate writes is readable by its user only, whatever the
// umask (the mode is set with fchmod / chmod, which the umask does not filter).
constexpr mode_t kFileMode = 0600;
constexpr mode_t kDirMode = 0700;

std::string errnoText(const char* what) { return std::string(what) + ": " + std::strerror(errno); }

bool writeAll(int fd, const char* p, size_t n, std::string* error) {
  while (n > 0) {
    ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      if (error) *error = errnoText("write failed");
      return false;
    }
    p += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}
}  // namespace

bool readWholeFile(const std::string& path, std::string& out, std::string* error) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (error) *error = errnoText("cannot open");
    return false;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    if (error) *error = "not a regular file";
    ::close(fd);
    return false;
  }
  out.resize(static_cast<size_t>(st.st_size));
  size_t got = 0;
  while (got < out.size()) {
    ssize_t r = ::read(fd, &out[got], out.size() - got);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;
    got += static_cast<size_t>(r);
  }
  out.resize(got);
  ::close(fd);
  return true;
}

int createPrivateFile(const std::string& path, int extra_flags) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | extra_flags, kFileMode);
  if (fd >= 0) ::fchmod(fd, kFileMode);
  return fd;
}

bool writeWholeFile(const std::string& path, const std::string& bytes, std::string* error) {
  int fd = createPrivateFile(path, 0);
  if (fd < 0) {
    if (error) *error = errnoText("cannot create");
    return false;
  }
  bool ok = writeAll(fd, bytes.data(), bytes.size(), error);
  ok = (::close(fd) == 0) && ok;
  return ok;
}

bool writeFileAtomic(const std::string& path, const std::string& bytes, std::string* error) {
  std::string tmp = path + ".part";
  int fd = createPrivateFile(tmp, 0);
  if (fd < 0) {
    if (error) *error = errnoText("cannot create");
    return false;
  }
  bool ok = writeAll(fd, bytes.data(), bytes.size(), error);
  if (ok && ::fdatasync(fd) != 0) {
    if (error) *error = errnoText("fsync failed");
    ok = false;
  }
  ::close(fd);
  if (ok && ::rename(tmp.c_str(), path.c_str()) != 0) {
    if (error) *error = errnoText("rename failed");
    ok = false;
  }
  if (!ok) {
    ::unlink(tmp.c_str());
    return false;
  }
  std::string dir = std::filesystem::path(path).parent_path().string();
  int dfd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return true;
}

bool appendAndSync(int fd, const std::string& bytes, std::string* error) {
  if (!writeAll(fd, bytes.data(), bytes.size(), error)) return false;
  if (::fdatasync(fd) != 0) {
    if (error) *error = errnoText("fsync failed");
    return false;
  }
  return true;
}

bool isDirectory(const std::string& path) {
  std::error_code ec;
  return std::filesystem::is_directory(path, ec);
}

bool makeDirectories(const std::string& path, std::string* error) {
  // Each missing component is made 0700 (mkdir's mode is filtered by the umask: chmod after).
  std::filesystem::path p;
  for (const auto& part : std::filesystem::path(path)) {
    p /= part;
    if (isDirectory(p.string())) continue;
    if (::mkdir(p.c_str(), kDirMode) != 0 && errno != EEXIST) {
      if (error) *error = "cannot create directory " + path + ": " + std::strerror(errno);
      return false;
    }
    ::chmod(p.c_str(), kDirMode);
  }
  if (!isDirectory(path)) {
    if (error) *error = "cannot create directory " + path + ": not a directory";
    return false;
  }
  return true;
}

bool makePrivate(const std::string& path) { return ::chmod(path.c_str(), kDirMode) == 0; }

}  // namespace tofgate
