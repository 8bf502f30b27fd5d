#pragma once
// A full disk for the tests of issue 16 §6: while a FileSizeLimit lives, no file of this process
// may grow past `bytes` (RLIMIT_FSIZE) and SIGXFSZ is ignored, so write() fails with EFBIG as it
// fails with ENOSPC on a full disk. The destructor restores both. No gtest here: the GUI tests
// (QTest) use it too.

#include <sys/resource.h>

#include <csignal>

namespace tofgate::test {

class FileSizeLimit {
 public:
  explicit FileSizeLimit(rlim_t bytes) : old_handler_(std::signal(SIGXFSZ, SIG_IGN)) {
    if (::getrlimit(RLIMIT_FSIZE, &old_) != 0) return;
    rlimit lower = old_;
    lower.rlim_cur = bytes;
    active_ = ::setrlimit(RLIMIT_FSIZE, &lower) == 0;
  }
  ~FileSizeLimit() { release(); }
  FileSizeLimit(const FileSizeLimit&) = delete;
  FileSizeLimit& operator=(const FileSizeLimit&) = delete;

  /// Whether the limit was set (check it: a test without it tests nothing).
  bool active() const { return active_; }
  /// Lifts the limit before the end of the scope (the files are written again from here).
  void release() {
    if (active_) ::setrlimit(RLIMIT_FSIZE, &old_);
    active_ = false;
    if (old_handler_ != SIG_ERR) std::signal(SIGXFSZ, old_handler_);
    old_handler_ = SIG_ERR;
  }

 private:
  rlimit old_{};
  bool active_ = false;
  void (*old_handler_)(int);
};

}  // namespace tofgate::test
