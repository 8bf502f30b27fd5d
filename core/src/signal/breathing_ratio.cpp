#include <algorithm>
#include <cmath>
#include <vector>

#include "tofgate/signal/breathing_ratio.h"

namespace tofgate {

double robustRangeMm(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.size() < 2) return NAN;
  std::sort(v.begin(), v.end());
  auto q = [&](double p) { return v[static_cast<size_t>(std::lround(p * (v.size() - 1)))]; };
  return q(0.95) - q(0.05);
}

void BreathingRatio::add(double t, double th, double ab) {
  s_.push_back({t, th, ab});
  while (!s_.empty() && s_.front().t < t - window_s_) s_.pop_front();
}

double BreathingRatio::thoraxAmplitudeMm() const {
  std::vector<double> v;
  for (auto& s : s_) v.push_back(s.th);
  return robustRangeMm(v);
}
double BreathingRatio::abdomenAmplitudeMm() const {
  std::vector<double> v;
  for (auto& s : s_) v.push_back(s.ab);
  return robustRangeMm(v);
}

double BreathingRatio::ratio() const {
  if (s_.size() < 4 || s_.back().t - s_.front().t < 0.25 * window_s_) return NAN;
  const double a = abdomenAmplitudeMm(), t = thoraxAmplitudeMm();
  if (!std::isfinite(a) || !std::isfinite(t) || !(a + t > 0)) return NAN;
  return a / (a + t);
}

}  // namespace tofgate
