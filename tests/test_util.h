#pragma once
// Shared helpers for the tests: temporary directories, statistics, CLI runs.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

namespace tofgate::test {

/// A fresh, empty directory below $TOFGATE_TEST_TMP (or /tmp), unique per test.
inline std::string freshDir(const std::string& leaf) {
  const char* base = std::getenv("TOFGATE_TEST_TMP");
  std::filesystem::path p = base ? base : "/tmp/tofgate_tests";
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  p /= std::string(info ? info->test_suite_name() : "x") + "." + (info ? info->name() : "y");
  p /= leaf;
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p.string();
}

inline std::string dataDir() {
#ifdef TOFGATE_TEST_DATA
  return TOFGATE_TEST_DATA;
#else
  return "../shared/data/real";
#endif
}

/// Quick mode (sanitizer builds): fewer seeds / shorter runs, same assertions.
inline bool quick() { return std::getenv("TOFGATE_TEST_QUICK") != nullptr; }
/// False under ThreadSanitizer (TOFGATE_TEST_NO_TIMING): the simulator renders 5-10x slower
/// there, far below its 25 fps, so real-time bounds in ms do not apply; what is decided
/// (reasons, order, nothing missed) is still checked.
inline bool timingChecks() { return std::getenv("TOFGATE_TEST_NO_TIMING") == nullptr; }

struct Fit {
  double r = NAN, slope = NAN, intercept = NAN;
  size_t n = 0;
};

/// Pearson r and least-squares slope of y on x, skipping pairs with a NaN.
inline Fit linearFit(const std::vector<double>& x, const std::vector<double>& y) {
  double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  size_t n = 0;
  for (size_t i = 0; i < x.size() && i < y.size(); ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
    ++n;
    sx += x[i];
    sy += y[i];
    sxx += x[i] * x[i];
    syy += y[i] * y[i];
    sxy += x[i] * y[i];
  }
  Fit f;
  f.n = n;
  if (n < 3) return f;
  const double cxx = sxx - sx * sx / n, cyy = syy - sy * sy / n, cxy = sxy - sx * sy / n;
  f.r = cxy / std::sqrt(cxx * cyy);
  f.slope = cxy / cxx;
  f.intercept = (sy - f.slope * sx) / n;
  return f;
}

/// Waits (polling every 5 ms) until p() holds or the timeout passes; returns p().
template <typename Pred>
bool waitFor(Pred p, double seconds) {
  auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    if (p()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return p();
}

/// The sample standard deviation of the finite values (about their mean, n - 1); NaN for
/// fewer than two. (The "static RMS" of the docs is this: the spread about the level.)
inline double stdDev(const std::vector<double>& v) {
  double m = 0, s = 0;
  size_t n = 0;
  for (double a : v)
    if (std::isfinite(a)) {
      m += a;
      ++n;
    }
  if (n < 2) return NAN;
  m /= n;
  for (double a : v)
    if (std::isfinite(a)) s += (a - m) * (a - m);
  return std::sqrt(s / (n - 1));
}

/// Makes sure de_DE.UTF-8 exists on this machine, generating it with localedef where it is
/// missing; true when it exists. Call before this process asks for the locale at all: glibc
/// remembers a missing locale archive at the first setlocale() that needs it, so a locale made
/// after a failed setlocale() is not seen by the same process (on a fresh Debian machine every
/// locale test would then skip). The check itself runs in a child (`locale -a`).
inline bool ensureGermanLocale() {
  static const bool have = [] {
    const char* probe = "locale -a 2>/dev/null | grep -qiE '^de_DE\\.utf-?8$'";
    if (std::system(probe) == 0) return true;
    if (std::system("localedef -i de_DE -f UTF-8 de_DE.UTF-8 >/dev/null 2>&1") != 0) return false;
    return std::system(probe) == 0;
  }();
  return have;
}

}  // namespace tofgate::test
