#pragma once
// Breathing-type ratio (seed paper 000, Table I "ratio": average abdominal breathing
// percentage): the abdominal share of the breathing amplitude over a sliding window (20 s),
// ratio = A_abdomen / (A_abdomen + A_thorax), A = 95th - 5th percentile of the ROI signal in
// the window (robust to noise and single outliers). NaN until the window holds 1/4 of its span.
#include <deque>
#include <vector>

namespace tofgate {

class BreathingRatio {
 public:
  explicit BreathingRatio(double window_s = 20.0) : window_s_(window_s) {}
  void add(double t_s, double thorax_mm, double abdomen_mm);
  double ratio() const;  ///< 0..1, or NaN
  double thoraxAmplitudeMm() const;
  double abdomenAmplitudeMm() const;
  void reset() { s_.clear(); }

 private:
  struct S {
    double t, th, ab;
  };
  double window_s_;
  std::deque<S> s_;
};

/// 95th - 5th percentile of values (NaNs skipped), NaN if empty.
double robustRangeMm(std::vector<double> values);

}  // namespace tofgate
