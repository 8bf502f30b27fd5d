#pragma once
// StallWatch: when a missing frame is a stall (issue 16 §2). The stall timeout follows the
// measured frame interval instead of a fixed value: timeout = max(2 x T, 50 ms), T the median
// of the last 31 arrival intervals on the steady clock (the nominal period of the source until
// 5 intervals are measured, 250 ms when neither is known). The engine waits for frames exactly
// until the deadline, so the beam holds within max(2.5 T, 60 ms) of the last frame (100 ms at
// 25 fps) with the rest as margin for scheduling: a frame one period late is a dropped frame
// already by the gate's own rule (a time gap > 1.8 T), so nothing later than 2 T is normal.
// Not thread-safe: the engine thread owns it.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

namespace tofgate {

class StallWatch {
 public:
  static constexpr double kFloorS = 0.050;    ///< never shorter (a 120 fps camera's jitter)
  static constexpr double kUnknownS = 0.250;  ///< nothing measured, no nominal rate
  static constexpr double kPeriods = 2.0;

  void setNominalFps(double fps) { nominal_period_s_ = fps > 0 ? 1.0 / fps : NAN; }
  /// A fixed timeout instead of the measured one (> 0), or back to measured (0).
  void setOverride(double s) { override_s_ = s > 0 ? s : 0; }
  void reset() {
    n_ = head_ = 0;
    last_s_ = NAN;
  }
  /// A frame arrived at steady time t (seconds).
  void arrived(double t) {
    if (std::isfinite(last_s_) && t >= last_s_) {
      intervals_[head_] = t - last_s_;
      head_ = (head_ + 1) % intervals_.size();
      n_ = std::min(n_ + 1, intervals_.size());
    }
    last_s_ = t;
  }
  double lastArrivalS() const { return last_s_; }
  /// The frame interval the timeout is derived from (s): measured, else nominal, else NaN.
  double intervalS() const {
    if (n_ >= 5) {
      std::array<double, 31> v{};
      std::copy(intervals_.begin(), intervals_.begin() + static_cast<std::ptrdiff_t>(n_), v.begin());
      auto mid = v.begin() + static_cast<std::ptrdiff_t>(n_ / 2);
      std::nth_element(v.begin(), mid, v.begin() + static_cast<std::ptrdiff_t>(n_));
      return *mid;
    }
    return nominal_period_s_;
  }
  double timeoutS() const {
    if (override_s_ > 0) return override_s_;
    const double t = intervalS();
    return std::isfinite(t) ? std::max(kPeriods * t, kFloorS) : kUnknownS;
  }
  /// Steady time at which the missing next frame becomes a stall (NaN before the first frame).
  double deadlineS() const { return last_s_ + timeoutS(); }

 private:
  std::array<double, 31> intervals_{};
  std::size_t n_ = 0, head_ = 0;
  double last_s_ = NAN;
  double nominal_period_s_ = NAN;
  double override_s_ = 0;
};

}  // namespace tofgate
