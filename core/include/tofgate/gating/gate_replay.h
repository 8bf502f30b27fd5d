#pragma once
// The gate replayed over a recorded signal, sample by sample as the live engine gates
// (GatingChannel), and the summary of the decisions: the one implementation behind
// `tofgate-cli gate` (issue 13 §3: it lived in the CLI).
#include <map>
#include <string>
#include <vector>

#include "tofgate/gating/gate.h"

namespace tofgate {

struct GateReplay {
  std::vector<GateDecision> decisions;   ///< one per sample
  std::vector<double> phase_rad;         ///< the breathing analysis' phase after each sample (NaN before it has one)
  std::vector<double> predicted_mm;      ///< cfg.predict: the prediction for t + horizon after each sample (NaN: none)
  unsigned long on_prediction_rows = 0;  ///< decisions whose window test used the prediction
  std::map<std::string, unsigned long> reasons;  ///< decisions per reason name
  unsigned long open_rows = 0;
  unsigned long transitions = 0;  ///< open <-> closed changes (the first opening counts)
  double first_open_s = NAN;      ///< signal time of the first open decision
  double open_s = 0;              ///< time the beam was on (each open sample counts the interval before it)
  double duty_cycle = NAN;        ///< open_s over the signal's span
};

/// t_s: seconds, increasing; mm: the gated signal in millimetres (NaN = missing);
/// prediction_horizon_s: how far ahead a cfg.predict gate looks (the system latency).
GateReplay replayGate(const GateConfig& cfg, const std::vector<double>& t_s, const std::vector<double>& mm,
                      double prediction_horizon_s = GatingChannel::kDefaultPredictionHorizonS);

}  // namespace tofgate
