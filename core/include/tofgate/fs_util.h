#pragma once
// Small POSIX file helpers with explicit error reporting (no exceptions).
// Patient data (issue 16 §7): every file these create is 0600 and every directory 0700,
// whatever the process's umask.
#include <string>

namespace tofgate {

bool readWholeFile(const std::string& path, std::string& out, std::string* error);
bool writeWholeFile(const std::string& path, const std::string& bytes, std::string* error);
/// Writes path.part, fsyncs it, renames it over path and fsyncs the directory: after a crash
/// the file is either absent or complete.
bool writeFileAtomic(const std::string& path, const std::string& bytes, std::string* error);
/// Appends bytes and fsyncs (used for per-frame timestamp lines).
bool appendAndSync(int fd, const std::string& bytes, std::string* error);
bool isDirectory(const std::string& path);
/// mkdir -p; the components it creates are 0700.
bool makeDirectories(const std::string& path, std::string* error);
/// An existing directory made 0700 (a recording into a directory the operator made).
bool makePrivate(const std::string& dir);
/// open(O_WRONLY | O_CREAT | O_TRUNC | extra_flags) with mode 0600 whatever the umask; -1 on error.
int createPrivateFile(const std::string& path, int extra_flags);

}  // namespace tofgate
