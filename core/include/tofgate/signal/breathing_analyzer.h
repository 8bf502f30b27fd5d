#pragma once
// Online (causal) breathing analysis of one respiratory signal (mm, anterior positive):
// filtering, end-inhale / end-exhale detection, phase, period, amplitude, regularity and
// baseline drift. Only past samples are used; irregular sample spacing and gaps are allowed.
//
// Filter: causal moving average over filter_window_s; its group delay (window / 2, 0.1 s by
// default) is subtracted from every event time, so events are stamped at the time of the
// extreme of the raw signal, not of the filtered one.
// Extremes: a turning-point detector with hysteresis: an end-inhale is declared once the
// filtered signal has fallen by more than h below its running maximum (h = max(0.3 mm,
// 25 % of the recent breath amplitude)), an end-exhale symmetrically. The amplitude scale is
// re-learnt from new data after a gap, and when no extreme was seen for two predicted periods
// while the signal moved less than 2 h (breathing that became shallower than the scale). The decision is
// therefore made about h of travel after the extreme; the event carries the extreme's time,
// taken as the centre of the run of samples within 0.4 h of the extreme value (the middle
// of a flat end-exhale dwell, not its noise-driven argmin).
//
// Phase convention: Varian RPM's (measured on the real export in ../shared/data/real: its
// phase column rises linearly in time from 0 at each "Z" mark to 2pi at the next one, and
// its "P" mark sits at phase pi, i.e. half-way in time - 0.4 to 1.1 s before the amplitude
// maximum in that file). So phase is in [0, 2pi), 0 at end-exhale, linear in time over the
// cycle; the true end-inhale (the amplitude maximum, detected separately as an event) lies at
// phase 2pi x inhale_fraction. Online, the phase after the last detected end-exhale advances
// at 2pi per predicted period (median of the recent ones) and keeps cycling through the
// detection delay of the next end-exhale, where it is re-anchored. With no end-exhale for
// 2 predicted periods (a breath-hold, apnoea) the phase becomes undefined (NaN).
#include <cmath>
#include <deque>
#include <vector>

#include "tofgate/stats.h"

namespace tofgate {

struct BreathingAnalyzerParams {
  double filter_window_s = 0.2;          ///< causal moving average (delay = half of it)
  double min_hysteresis_mm = 0.3;        ///< smallest excursion accepted as a breath extreme
  double hysteresis_fraction = 0.25;     ///< of the recent breath amplitude
  double min_half_cycle_s = 0.4;         ///< shortest accepted inhale or exhale ...
  double min_half_cycle_fraction = 0.0;  ///< ... or this fraction of the recent period
  double startup_window_s = 8.0;         ///< range used for h before the first breath is seen
  int history = 5;                       ///< breaths kept for the medians and CVs
  double max_gap_s = 1.0;                ///< a longer gap restarts the extreme detector
  double baseline_tolerance_mm = 3.0;    ///< drift of the end-exhale level that raises the alarm
};

enum class BreathEvent { None, EndExhale, EndInhale };

struct BreathingState {
  double t_s = NAN;
  double value_mm = NAN;     ///< raw input (NaN: invalid sample)
  double filtered_mm = NAN;  ///< causal moving average
  bool valid = false;
  bool settled = false;                   ///< two end-inhales and two end-exhales seen since the last restart
  double phase_rad = NAN;                 ///< [0, 2pi), NaN until settled or after a gap
  BreathEvent event = BreathEvent::None;  ///< detected with this sample
  double event_t_s = NAN;                 ///< when the extreme happened (earlier than t_s)
  double event_value_mm = NAN;
  double period_s = NAN;      ///< median of the recent cycles
  double amplitude_mm = NAN;  ///< median peak-to-trough of the recent half cycles
  double period_cv = NAN;     ///< coefficient of variation (regularity: small is regular)
  double amplitude_cv = NAN;
  double inhale_fraction = NAN;        ///< inhale time / period
  double end_exhale_mm = NAN;          ///< median recent end-exhale level (the baseline)
  double end_inhale_mm = NAN;          ///< median recent end-inhale level
  double baseline_reference_mm = NAN;  ///< end-exhale level when the analysis settled
  double baseline_drift_mm = NAN;
  bool baseline_alarm = false;  ///< |drift| > baseline_tolerance_mm
  int breaths = 0;              ///< end-exhales seen so far
  int scale_relearned = 0;      ///< times the amplitude scale was re-learnt without a gap
};

class BreathingAnalyzer {
 public:
  explicit BreathingAnalyzer(BreathingAnalyzerParams p = {});
  /// One sample (value NaN for an invalid sample). A time earlier than the last valid sample's
  /// restarts the analysis as after a gap (restart()).
  const BreathingState& update(double t_s, double value_mm);
  /// Starts the turning points, the filter and the amplitude scale again from the next sample,
  /// as after a gap (a camera clock jump); the drift alarm's baseline reference is kept.
  void restart();
  const BreathingState& state() const { return st_; }
  /// The end-exhale level now becomes the reference of the drift alarm.
  void resetBaselineReference();
  void reset();
  const BreathingAnalyzerParams& params() const { return p_; }

 private:
  enum class Mode { Unknown, Rising, Falling };
  void restartDetector();
  void recordEvent(BreathEvent e, double t, double v);
  void updateSummary();
  double hysteresis() const;
  double startupRange() const;  ///< range of the startup window's samples (mm), 0 when empty
  double extremeCentre(double t_ext, double v_ext, double band);
  BreathingAnalyzerParams p_;
  BreathingState st_;
  std::deque<std::pair<double, double>> window_;  // filter window (t, v)
  double window_sum_ = 0;
  std::deque<std::pair<double, double>> startup_;  // (t, filtered) for the startup range
  std::deque<std::pair<double, double>> seg_;      // (t, filtered) since the last extreme
  Mode mode_ = Mode::Unknown;
  double max_v_ = -INFINITY, max_t_ = NAN, min_v_ = INFINITY, min_t_ = NAN;
  double last_valid_t_ = NAN;
  double restart_t_ = NAN;  // first valid sample since the last (re)start
  BreathEvent last_event_ = BreathEvent::None;
  double last_event_t_ = NAN, last_ee_t_ = NAN, last_ei_t_ = NAN;
  double last_ee_v_ = NAN, last_ei_v_ = NAN;
  int ee_since_restart_ = 0, ei_since_restart_ = 0;
  std::deque<double> periods_, amplitudes_, inhale_s_, exhale_s_, ee_levels_, ei_levels_;
};

/// Wraps an angle into [0, 2pi).
double wrapPhase(double a);
/// Signed smallest difference a - b of two phases, in (-pi, pi].
double phaseDifference(double a, double b);

}  // namespace tofgate
