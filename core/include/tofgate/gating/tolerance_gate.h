#pragma once
// The beam on the patient's position (issue 34 §3/§4): the 6-DoF deviation of the motion monitor
// (tofgate/setup/motion_monitor.h) against tolerances per axis and on the magnitude, with a dwell
// time before the beam may come back; or, for deep-inspiration breath hold (DIBH), the vertical
// deviation against a window [low, high] mm (the other axes keep their tolerances).
//
// Decision rule per frame, the first that applies wins:
//   1. the source's fail-safe causes (lost, stalled, paused, a frame dropped): closed with them;
//   2. no deviation, the monitor starting or the surface not matched (occluded by staff, the
//      patient out of the view, a wrong reference or room): closed, surface-not-matched;
//      the monitor still learning the breathing: closed, not-settled;
//   3. an axis beyond its tolerance (lat, long, vert, pitch, roll, yaw, then the magnitude):
//      closed at once, position-out-of-tolerance, the channel named (dev_long, ...);
//   4. inside every tolerance but closed: open once it has been inside for dwell_s
//      (reason reopening until then).
// The channel names are those of the signals CSV without the unit: dev_lat ... dev_mag; the
// value is in mm, or degrees for dev_pitch / dev_roll / dev_yaw.
#include <string>
#include <vector>

#include "tofgate/gating/gate.h"

namespace tofgate {

namespace setup {
struct DeviationSample;
}

struct ToleranceConfig {
  bool enabled = false;
  double lat_mm = 3, long_mm = 3, vert_mm = 3;
  double pitch_deg = 2, roll_deg = 2, yaw_deg = 2;
  double mag_mm = 3;
  double dwell_s = 0.5;  ///< inside every tolerance this long before the beam comes back
  /// DIBH: the vertical deviation within [dibh_low_mm, dibh_high_mm] instead of +-vert_mm.
  bool dibh = false;
  double dibh_low_mm = -3, dibh_high_mm = 3;
  std::string site = "default";  ///< the preset the values came from
  /// DIBH: a breath hold is a run of frames with the vertical deviation inside the window that
  /// lasts at least this long (an inhale passing through the window is not one).
  double min_hold_s = 1.0;
};

/// DIBH breath holds so far (issue 34 §4): completed ones and the current one once it is
/// min_hold_s long. Times from the frames' times (s).
struct BreathHoldStats {
  int holds = 0;
  double current_s = NAN;  ///< the hold in progress (NaN: none)
  double total_s = 0, longest_s = NAN, shortest_s = NAN;
};

/// The treatment-site presets (name, translations mm, rotations degrees, magnitude mm):
/// default / thorax 3 / 2 / 3; cranial-srs 1 / 1 / 1; head-neck 2 / 2 / 2; breast 5 / 3 / 5;
/// abdomen-pelvis 3 / 2 / 5; extremity 5 / 3 / 5. tofgate's own defaults for a department to
/// adapt (published practice varies), not a recommendation.
std::vector<std::string> toleranceSites();
/// Throws std::invalid_argument naming the presets for an unknown site.
ToleranceConfig tolerancePreset(const std::string& site);

struct ToleranceDecision {
  bool open = false;
  GateReason reason = GateReason::Off;
  std::string channel = "dev";   ///< the deciding channel (dev_long, ...), "dev" for the monitor itself
  double value = NAN;            ///< that channel's value (mm or degrees)
  double duty_cycle = NAN;       ///< open fraction since the start (paused time not counted)
  std::string message;           ///< the monitor's message when not matched or learning
  BreathHoldStats breath_holds;  ///< DIBH only
};

class ToleranceGate {
 public:
  explicit ToleranceGate(ToleranceConfig cfg = {}) : cfg_(cfg) {}
  void setConfig(const ToleranceConfig& cfg);
  const ToleranceConfig& config() const { return cfg_; }
  /// s: this frame's deviation (nullptr: none was computed).
  ToleranceDecision update(double t_s, const setup::DeviationSample* s, bool source_lost, bool frame_dropped,
                           bool clock_jump);
  /// A frameless decision (the engine's stall / loss / pause results).
  ToleranceDecision noFrame(double t_s, bool lost, bool paused);
  void reset();

 private:
  ToleranceDecision close(double t_s, GateReason why, const std::string& channel, double value, bool counts = true);
  void account(double t_s, bool open, bool counts);
  /// DIBH: this frame inside the window (a valid deviation) or not; then the statistics.
  void trackHold(double t_s, bool in_window);
  BreathHoldStats holdStats() const;
  ToleranceConfig cfg_;
  bool open_ = false;
  double inside_since_ = NAN;
  double last_t_ = NAN, open_s_ = 0, span_s_ = 0;
  double hold_start_ = NAN, hold_last_ = NAN;  ///< the run inside the DIBH window
  BreathHoldStats holds_;                      ///< the completed holds
};

}  // namespace tofgate
