#include "tofgate/gating/gate_replay.h"

#include <cmath>

namespace tofgate {

GateReplay replayGate(const GateConfig& cfg, const std::vector<double>& t, const std::vector<double>& v,
                      double prediction_horizon_s) {
  GateReplay r;
  GatingChannel ch(cfg, BreathingAnalyzerParams{}, prediction_horizon_s);
  bool prev_open = false;
  for (size_t i = 0; i < t.size(); ++i) {
    GateInput in;
    in.t_s = t[i];
    in.value_mm = i < v.size() ? v[i] : NAN;
    const GateDecision d = ch.update(in);
    r.decisions.push_back(d);
    r.phase_rad.push_back(ch.analysis().phase_rad);
    r.predicted_mm.push_back(d.predicted_mm);
    r.on_prediction_rows += d.on_prediction;
    ++r.reasons[toString(d.reason)];
    r.open_rows += d.open;
    if (d.open != prev_open) ++r.transitions;
    if (d.open && !std::isfinite(r.first_open_s)) r.first_open_s = t[i];
    if (prev_open && i > 0) r.open_s += t[i] - t[i - 1];
    prev_open = d.open;
  }
  const double span = t.empty() ? 0 : t.back() - t.front();
  r.duty_cycle = span > 0 ? r.open_s / span : NAN;
  return r;
}

}  // namespace tofgate
