#include "tofgate/signal/trace_compare.h"

#include <algorithm>

namespace tofgate {

double interpolateAt(const std::vector<double>& t, const std::vector<double>& v, double x) {
  if (t.size() < 2 || !(x >= t.front()) || !(x <= t.back())) return NAN;
  const size_t i = std::upper_bound(t.begin(), t.end(), x) - t.begin();
  if (i == 0) return v[0];
  if (i >= t.size()) return v.back();
  const double a = (x - t[i - 1]) / (t[i] - t[i - 1]);
  return v[i - 1] + a * (v[i] - v[i - 1]);  // NaN propagates from either neighbour
}

namespace {
// Normalised correlation of a[k] and b[k + shift] over the pairs where both are finite.
double correlationAt(const std::vector<double>& a, const std::vector<double>& b, long shift, size_t* n_out) {
  PairSums p;
  const long na = static_cast<long>(a.size()), nb = static_cast<long>(b.size());
  for (long k = std::max(0L, -shift); k < na && k + shift < nb; ++k) {
    const double x = a[k], y = b[k + shift];
    if (std::isfinite(x) && std::isfinite(y)) p.add(x, y);
  }
  if (n_out) *n_out = p.n;
  return p.n < 10 ? NAN : p.pearson();
}
}  // namespace

TraceComparison compareTraces(const std::vector<double>& sig_t, const std::vector<double>& sig_v,
                              const std::vector<double>& ref_t, const std::vector<double>& ref_v,
                              const CompareOptions& opt) {
  TraceComparison out;
  if (sig_t.size() < 2 || ref_t.size() < 2) return out;
  // Uniform grids on each series' own span (lags may reach past the overlap).
  auto grid = [&](const std::vector<double>& t, const std::vector<double>& v, double t0) {
    std::vector<double> g;
    for (double x = t0; x <= t.back(); x += opt.grid_s) g.push_back(interpolateAt(t, v, x));
    return g;
  };
  const double s0 = sig_t.front(), r0 = s0 + std::ceil((ref_t.front() - s0) / opt.grid_s) * opt.grid_s;
  auto gs = grid(sig_t, sig_v, s0);
  auto gr = grid(ref_t, ref_v, r0);
  const long offset = std::lround((r0 - s0) / opt.grid_s);  // gr[k] is at gs index k + offset
  double lag = 0;
  if (opt.estimate_lag) {
    const long m = std::lround(opt.max_lag_s / opt.grid_s);
    std::vector<double> c(2 * m + 1, NAN);
    long best = -1;
    for (long L = -m; L <= m; ++L) {
      // ref(t) vs sig(t - L): pair gs[k] with gr at time (k + L) -> gr index k + L - offset.
      c[L + m] = correlationAt(gs, gr, L - offset, nullptr);
      if (std::isfinite(c[L + m]) && (best < 0 || c[L + m] > c[best])) best = L + m;
    }
    if (best < 0) return out;
    // Breathing is nearly periodic: local maxima one period apart can be almost as high.
    // Among the local maxima within 0.02 of the best, take the smallest |lag|.
    for (long i = 1; i < 2 * m; ++i) {
      if (!std::isfinite(c[i]) || !(c[i] >= c[i - 1] && c[i] >= c[i + 1])) continue;
      if (c[i] >= c[best] - 0.02 && std::labs(i - m) < std::labs(best - m)) best = i;
    }
    double frac = 0;
    if (best > 0 && best < 2 * m && std::isfinite(c[best - 1]) && std::isfinite(c[best + 1])) {
      const double den = c[best - 1] - 2 * c[best] + c[best + 1];
      if (den < 0) frac = 0.5 * (c[best - 1] - c[best + 1]) / den;
    }
    lag = (best - m + frac) * opt.grid_s;
    out.peak_correlation = c[best];
  }
  out.lag_s = lag;
  // Pearson and Bland-Altman on the signal's own samples against the shifted reference.
  std::vector<double> d;
  PairSums p;
  for (size_t i = 0; i < sig_t.size(); ++i) {
    const double x = sig_v[i], y = interpolateAt(ref_t, ref_v, sig_t[i] + lag);
    if (!std::isfinite(x) || !std::isfinite(y)) continue;
    p.add(x, y);
    d.push_back(x - y);
  }
  const size_t n = d.size();
  out.pairs = n;
  if (n < 3) return out;
  out.pearson_r = p.pearson();
  double mean = 0;
  for (double x : d) mean += x;
  mean /= n;
  double ss = 0;
  for (double x : d) ss += (x - mean) * (x - mean);
  out.bias = mean;
  out.sd = std::sqrt(ss / (n - 1));
  out.loa_low = mean - 1.96 * out.sd;
  out.loa_high = mean + 1.96 * out.sd;
  return out;
}

}  // namespace tofgate
