#pragma once
// Breathing rate and amplitude of a signal window (for the operator's display).
// Amplitude: 95th - 5th percentile (mm). Rate: full cycles between upward crossings of the
// window's mid level with a hysteresis of a quarter amplitude, in breaths per minute.
#include <vector>

namespace tofgate {

struct BreathingStats {
  double amplitude_mm = 0;
  double rate_bpm = 0;  ///< NaN when fewer than two cycles are in the window
  double mean_mm = 0;
};

BreathingStats breathingStats(const std::vector<double>& t_s, const std::vector<double>& v_mm);

}  // namespace tofgate
