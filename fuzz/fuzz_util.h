#pragma once
// Shared by the libFuzzer targets (issue 16 §3): the input as a string, a scratch file per
// process for the readers that take a path. A reader's own error type is the expected outcome
// of bad input; anything else escaping (std::out_of_range, bad_alloc, a crash, a sanitizer
// report, more than 1 s on one input) is a finding.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

namespace tofgate::fuzz {

inline std::string text(const std::uint8_t* data, std::size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

inline std::string scratchDir() {
  const char* t = std::getenv("TMPDIR");
  return std::string(t && *t ? t : "/tmp") + "/tofgate_fuzz_" + std::to_string(::getpid());
}

/// Writes bytes to a file of this process (truncated each time) and returns its path.
inline std::string scratchFile(const std::string& bytes, const char* name) {
  const std::string path = scratchDir() + "_" + name;
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) std::abort();
  std::fclose(f);
  return path;
}

}  // namespace tofgate::fuzz
