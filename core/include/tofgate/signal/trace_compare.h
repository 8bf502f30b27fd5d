#pragma once
// Comparison of a respiratory signal with a reference (RPM, belt): time lag by normalised
// cross-correlation, Pearson r after alignment, Bland-Altman statistics (the evaluation of
// the seed paper 000, Table I: correlation of the ToF ROI signals with a reference).
//
// Lag convention: lag_s > 0 means the reference is late: ref(t) ~ signal(t - lag_s).
// Both series are resampled (linear interpolation, NaN gaps kept as gaps) on a uniform
// 10 ms grid over their overlap; the correlation peak within +-max_lag_s is refined by a
// parabola through its neighbours. Breathing is nearly periodic, so of the local maxima
// within 0.02 of the highest the one with the smallest |lag| is taken (no period slips).
#include <cmath>
#include <cstddef>
#include <vector>

namespace tofgate {

/// The running sums of Pearson's r over (a, b) pairs (the lag searches of compareTraces and of
/// the ToF-tracker calibration).
struct PairSums {
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  size_t n = 0;
  void add(double a, double b) {
    sa += a;
    sb += b;
    saa += a * a;
    sbb += b * b;
    sab += a * b;
    ++n;
  }
  /// NaN when either side has no variance (or no pairs).
  double pearson() const {
    const double cov = sab - sa * sb / n, va = saa - sa * sa / n, vb = sbb - sb * sb / n;
    return va > 0 && vb > 0 ? cov / std::sqrt(va * vb) : NAN;
  }
};

struct TraceComparison {
  double lag_s = NAN;
  double peak_correlation = NAN;  ///< of the cross-correlation at the lag
  double pearson_r = NAN;         ///< signal vs reference shifted by the lag
  size_t pairs = 0;               ///< samples compared
  // Bland-Altman (signal - reference, in their units).
  double bias = NAN, sd = NAN, loa_low = NAN, loa_high = NAN;
};

struct CompareOptions {
  double max_lag_s = 5.0;
  double grid_s = 0.01;
  bool estimate_lag = true;  ///< false: lag 0
};

TraceComparison compareTraces(const std::vector<double>& sig_t, const std::vector<double>& sig_v,
                              const std::vector<double>& ref_t, const std::vector<double>& ref_v,
                              const CompareOptions& opt = {});

/// Linear interpolation of (t, v) at x; NaN outside the range or next to a NaN sample.
double interpolateAt(const std::vector<double>& t, const std::vector<double>& v, double x);

}  // namespace tofgate
