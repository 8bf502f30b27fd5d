#include "tofgate/signal/breathing_stats.h"

#include <cmath>

#include "tofgate/signal/breathing_ratio.h"

namespace tofgate {

BreathingStats breathingStats(const std::vector<double>& t, const std::vector<double>& v) {
  BreathingStats s;
  s.rate_bpm = NAN;
  s.amplitude_mm = robustRangeMm(v);
  double m = 0;
  size_t n = 0;
  for (double x : v)
    if (std::isfinite(x)) {
      m += x;
      ++n;
    }
  if (n == 0 || !std::isfinite(s.amplitude_mm)) {
    s.amplitude_mm = NAN;
    s.mean_mm = NAN;
    return s;
  }
  m /= n;
  s.mean_mm = m;
  const double hy = 0.25 * s.amplitude_mm;
  if (!(hy > 0)) return s;
  bool below = false;
  std::vector<double> ups;
  for (size_t i = 0; i < v.size() && i < t.size(); ++i) {
    if (!std::isfinite(v[i])) continue;
    if (v[i] < m - hy) below = true;
    else if (below && v[i] > m + hy) {
      ups.push_back(t[i]);
      below = false;
    }
  }
  if (ups.size() >= 3) s.rate_bpm = 60.0 * (ups.size() - 1) / (ups.back() - ups.front());
  return s;
}

}  // namespace tofgate
