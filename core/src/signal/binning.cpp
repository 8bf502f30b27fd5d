#include "tofgate/signal/binning.h"

#include <algorithm>
#include <cmath>

#include "tofgate/signal/breathing_analyzer.h"
#include "tofgate/stats.h"

namespace tofgate {

BinnedTrace binTrace(const std::vector<double>& t, const std::vector<double>& v, int bins) {
  BinnedTrace out;
  const size_t n = t.size();
  out.phase_rad.assign(n, NAN);
  out.phase_bin.assign(n, -1);
  out.amplitude_bin.assign(n, -1);
  out.inhale.assign(n, -1);
  if (bins < 1 || n == 0) return out;
  // Extremes over the whole trace: (time, phase at that time).
  BreathingAnalyzer an;
  std::vector<std::pair<double, double>> ev;
  for (size_t i = 0; i < n; ++i) {
    const auto& s = an.update(t[i], v[i]);
    if (s.event == BreathEvent::EndExhale) {
      ev.emplace_back(s.event_t_s, 0.0);
      out.end_exhale_t_s.push_back(s.event_t_s);
    } else if (s.event == BreathEvent::EndInhale) {
      out.end_inhale_t_s.push_back(s.event_t_s);
    }
  }
  std::vector<double> finite;
  for (double x : v)
    if (std::isfinite(x)) finite.push_back(x);
  const double lo = percentileOf(finite, 0.05), hi = percentileOf(finite, 0.95);
  size_t e = 0;
  for (size_t i = 0; i < n; ++i) {
    if (std::isfinite(v[i]) && hi > lo) {
      const double a = std::clamp((v[i] - lo) / (hi - lo), 0.0, 1.0 - 1e-12);
      out.amplitude_bin[i] = static_cast<int>(a * bins);
    }
    while (e + 1 < ev.size() && ev[e + 1].first <= t[i]) ++e;
    if (ev.size() < 2 || t[i] < ev[e].first || e + 1 >= ev.size()) continue;
    const double ta = ev[e].first, tb = ev[e + 1].first;
    if (tb <= ta) continue;
    const double ph = wrapPhase(2 * M_PI * (t[i] - ta) / (tb - ta));
    out.phase_rad[i] = ph;
    out.phase_bin[i] = std::min(bins - 1, static_cast<int>(ph / (2 * M_PI) * bins));
    // Inhale: between this cycle's end-exhale and its end-inhale (the amplitude maximum).
    auto ei = std::upper_bound(out.end_inhale_t_s.begin(), out.end_inhale_t_s.end(), ta);
    out.inhale[i] = (ei != out.end_inhale_t_s.end() && *ei < tb) ? (t[i] < *ei ? 1 : 0) : -1;
  }
  return out;
}

}  // namespace tofgate
