#include "tofgate/stats.h"

#include <algorithm>
#include <cmath>

namespace tofgate {

double medianOf(std::vector<double> v) {
  if (v.empty()) return NAN;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  if (v.size() % 2) return v[m];
  const double hi = v[m];
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + m));
}

double percentileOf(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double rank = std::ceil(std::clamp(p, 0.0, 1.0) * v.size());
  return v[static_cast<size_t>(std::clamp<double>(rank - 1, 0, v.size() - 1))];
}

double meanOf(const std::vector<double>& v) {
  if (v.empty()) return NAN;
  double s = 0;
  for (double x : v) s += x;
  return s / v.size();
}

double stddevOf(const std::vector<double>& v) {
  if (v.size() < 2) return NAN;
  const double m = meanOf(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / (v.size() - 1));
}

}  // namespace tofgate
