#pragma once
// Small POSIX file helpers with explicit error reporting (no exceptions).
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
bool makeDirectories(const std::string& path, std::string* error);

}  // namespace tofgate
