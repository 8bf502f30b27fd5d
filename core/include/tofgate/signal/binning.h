#pragma once
// Retrospective 4D-CT sorting: every sample of a whole recorded trace gets a respiratory
// phase and a phase bin and an amplitude bin.
// Phase: the end-exhales are found over the whole trace with the BreathingAnalyzer's detector
// (event times corrected for its filter delay); phase then rises linearly in time from 0 at
// one end-exhale to 2pi at the next (the RPM convention, see breathing_analyzer.h), so it is
// exact at every end-exhale rather than predicted. Samples before the first or after the last
// end-exhale get no phase (bin -1).
// Phase bin b in 0..N-1 covers [2pi b/N, 2pi (b+1)/N): bin 0 starts at end-exhale.
// Amplitude bin b in 0..N-1 covers the b-th N-th of the trace's 5th..95th percentile range
// (clamped); inhale tells the rising part of the cycle (end-exhale to the detected
// end-inhale) from the falling part, as amplitude binning needs.
#include <vector>

namespace tofgate {

struct BinnedTrace {
  std::vector<double> phase_rad;   ///< NaN where undefined
  std::vector<int> phase_bin;      ///< -1 where undefined
  std::vector<int> amplitude_bin;  ///< -1 for a NaN value
  std::vector<int> inhale;         ///< 1 inhale, 0 exhale, -1 undefined
  std::vector<double> end_exhale_t_s, end_inhale_t_s;
};

BinnedTrace binTrace(const std::vector<double>& t_s, const std::vector<double>& v_mm, int bins);

}  // namespace tofgate
