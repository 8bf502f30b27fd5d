#pragma once
// Beam gating on one respiratory signal: amplitude window (mm or % of the recent breathing
// range), phase window, or breath-hold (DIBH) window with a hold timer; hysteresis and a
// minimum dwell against chatter; fail-safe closure with a reason.
//
// Decision rule, evaluated once per sample, in this order (the first that applies wins):
//   1. fail-safe causes close the gate in the same sample: source lost, source stalled
//      (no frame within the engine's stall timeout, StallWatch: 2 x the measured frame
//      interval), camera clock jump, frame dropped (ring overflow, a frame gated later than
//      the stall timeout, or a time gap > 1.8 x the usual spacing), ROI missing, ROI empty / fewer than min_roi_points,
//      invalid (NaN) value, outlier jump (|dv| > max_jump_mm + max_speed_mm_s * dt; the gate then stays closed for
//      outlier_quarantine_s), analysis not settled (first breaths, or after a gap);
//   2. outside the window: closed at once (the beam is never on outside the window);
//   3. inside the window but closed: it opens only when the sample is at least the
//      hysteresis margin inside the window and the gate has been closed for min_dwell_s;
//   4. breath-hold: open while inside the window, until the hold has lasted max_hold_s; then
//      closed ("hold too long") until the value leaves the window.
// Window units: Amplitude low/high in mm of the signal; AmplitudePercent low/high in % of
// the recent range (0 % = median end-exhale level, 100 % = median end-inhale level; a bound
// at 0 % or below / 100 % or above is open-ended);
// Phase low/high in radians (the RPM convention of BreathingAnalyzer; low > high wraps
// through 0); BreathHold low = level (mm), high = tolerance (mm, half width).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>

#include "tofgate/signal/breathing_analyzer.h"
#include "tofgate/signal/prediction.h"

namespace tofgate {

/// Amplitude: an absolute height window (mm). AmplitudeBaseline: the same in mm relative to
/// the end-exhale baseline reference (BreathingState::baseline_reference_mm, fixed when the
/// analysis settled, not following drift - a drifting patient leaves the window and the beam
/// holds). AmplitudePercent: % of the recent end-exhale..end-inhale range. Phase: radians.
enum class GateMode { Off, Amplitude, AmplitudePercent, Phase, BreathHold, AmplitudeBaseline };
const char* toString(GateMode m);
bool parseGateMode(const std::string& s, GateMode* out);

enum class GateReason : std::uint8_t {
  Open,  ///< beam enabled
  Off,   ///< gating not configured for this ROI
  SourceLost,
  SourceStalled,
  FrameDropped,
  RoiMissing,
  RoiEmpty,
  TooFewPoints,
  InvalidSample,
  OutlierJump,
  NotSettled,
  OutsideWindow,
  Reopening,  ///< back inside, waiting for the hysteresis margin / minimum dwell
  HoldTooLong,
  // A marker channel (issue 14 §5: a tracker marker's AP channel gated like an ROI).
  MarkerOutOfView,  ///< the marker is not seen (out of view, occluded, not identified)
  TrackerLost,      ///< the tracker stream is lost or stopped
  TrackerStale,     ///< no tracker sample near this frame's time
  SourcePaused,     ///< playback paused by the operator (not counted in the duty cycle)
  ClockJump,        ///< the camera's frame times stepped (backwards, or ahead of the deliveries)
  /// Gating on the predicted signal, but the recent prediction error is above the channel's
  /// limit (irregular breathing, a cough): the window is tested on the measured signal, and a
  /// closed gate gives this reason instead of outside-window / reopening.
  PredictionUnreliable,
  // The patient's position (issue 34: the motion monitor's deviation against its tolerances).
  PositionOutOfTolerance,  ///< an axis (named by the channel, dev_long ...) beyond its tolerance
  SurfaceNotMatched,       ///< the live surface does not match the reference (occluded, out of view, wrong reference)
};
/// Short machine name, e.g. "outside-window" (CSV, stream, logs).
const char* toString(GateReason r);
/// Operator text, e.g. "signal outside the gating window".
const char* describe(GateReason r);
bool isFailSafe(GateReason r);

struct GateConfig {
  GateMode mode = GateMode::Off;
  double low = 0, high = 0;         ///< see the header comment for the units per mode
  double hysteresis_mm = 0.5;       ///< amplitude modes (capped at a quarter of the window)
  double hysteresis_percent = 5.0;  ///< AmplitudePercent
  double hysteresis_rad = 0.05;     ///< Phase
  double min_dwell_s = 0.2;         ///< closed at least this long before re-opening
  double max_hold_s = 20.0;         ///< breath-hold timer
  std::size_t min_roi_points = 30;
  double max_jump_mm = 4.0;
  double max_speed_mm_s = 80.0;
  double outlier_quarantine_s = 0.3;
  bool require_settled = true;  ///< also for Amplitude and BreathHold modes
  /// Latency compensation: the window is tested on the signal predicted the system latency
  /// ahead (GatingChannel's horizon; prediction.h, ensemble method) instead of the measured
  /// one - the beam then switches when the patient's signal crosses the window, not one
  /// latency later. Fail-safe checks (jumps, gaps, settling) stay on the measured signal.
  bool predict = false;
  /// The confidence rule: while the prediction's recent RMS error (5 s) is above this (mm),
  /// or the predictor is not ready, the measured signal decides (reason prediction-unreliable
  /// when that holds the beam); it is trusted again below 80 % of it.
  double predict_max_error_mm = 1.0;

  /// A window in the mode's units, every other setting at its default.
  static GateConfig window(GateMode m, double lo, double hi) {
    GateConfig c;
    c.mode = m;
    c.low = lo;
    c.high = hi;
    return c;
  }
};

/// What the gate sees of one sample.
struct GateInput {
  double t_s = NAN;
  double value_mm = NAN;
  bool source_lost = false;
  bool source_stalled = false;
  /// The source is paused by the operator (a recording's playback): the beam holds, and the
  /// time does not count in the duty cycle (it is not treatment time).
  bool source_paused = false;
  bool frame_dropped = false;
  /// The camera's clock stepped at this sample (Engine: against the delivery times); the
  /// analysis restarts as after a gap.
  bool clock_jump = false;
  bool roi_present = true;
  std::size_t roi_points = std::numeric_limits<std::size_t>::max();  ///< max: not known
  /// A marker channel's own fail-safe reason (MarkerOutOfView, TrackerLost, TrackerStale), or
  /// Open when the marker's value is there.
  GateReason tracker_fault = GateReason::Open;
  /// Latency compensation (GatingChannel fills these): the value, or phase, the window is
  /// tested on instead of value_mm / the analysis' phase (NaN: the measured ones); the
  /// channel's prediction for t + horizon (NaN: none); the prediction is asked for but not
  /// trusted now.
  double window_value_mm = NAN;
  double window_phase_rad = NAN;
  double predicted_mm = NAN;
  double prediction_horizon_s = NAN;
  bool prediction_unreliable = false;
};

struct GateDecision {
  double t_s = NAN;
  bool open = false;
  GateReason reason = GateReason::Off;
  double window_low_mm = NAN, window_high_mm = NAN;  ///< the window in signal units now
  double hold_s = 0;                                 ///< breath-hold: time inside so far
  double duty_cycle = NAN;                           ///< open fraction since the last reset
  double predicted_mm = NAN;                         ///< the channel's prediction for t + horizon (NaN: none)
  bool on_prediction = false;                        ///< the window was tested on the predicted signal
  bool predicting = false;            ///< the channel gates on the predicted signal (GateConfig::predict)
  double prediction_horizon_s = NAN;  ///< how far ahead predicted_mm is, s
};

class GateController {
 public:
  explicit GateController(GateConfig cfg = {});
  GateDecision update(const GateInput& in, const BreathingState& analysis);
  const GateConfig& config() const { return cfg_; }
  void setConfig(const GateConfig& cfg);
  const GateDecision& last() const { return last_; }
  void reset();

 private:
  bool windowFor(const BreathingState& a, double* lo, double* hi) const;
  GateConfig cfg_;
  GateDecision last_;
  double prev_t_ = NAN, prev_v_ = NAN, median_dt_ = NAN;
  bool paused_before_ = false;  ///< the previous input was paused: the interval since is not counted
  double quarantine_until_ = -INFINITY;
  double closed_since_ = NAN;
  double hold_start_ = NAN;
  bool hold_expired_ = false;
  double open_time_ = 0, total_time_ = 0;
};

/// The predictor a channel gated on its predicted signal uses (ensemble, 0.04 s grid: ready
/// after ~5 s, no training minute), horizon_s ahead; also the signals CSV's <roi>_pred_mm.
PredictionParams gatePredictionParams(double horizon_s);

/// One ROI's analysis and gate together (what the engine, the CLI and the tests run); with
/// GateConfig::predict, also the channel's predictor (prediction_horizon_s ahead).
class GatingChannel {
 public:
  explicit GatingChannel(GateConfig gate = {}, BreathingAnalyzerParams analysis = {},
                         double prediction_horizon_s = kDefaultPredictionHorizonS);
  /// in.value_mm is fed to the analyzer (NaN when the sample is invalid or absent).
  GateDecision update(const GateInput& in);
  const BreathingState& analysis() const { return analyzer_.state(); }
  BreathingAnalyzer& analyzer() { return analyzer_; }
  GateController& gate() { return gate_; }
  const GateDecision& last() const { return gate_.last(); }
  /// New gate settings (restarts the gate; the predictor is made or dropped with `predict`).
  void setConfig(const GateConfig& cfg);
  /// The prediction's horizon, s (the system latency); a change restarts the predictor.
  void setPredictionHorizon(double s);
  double predictionHorizonS() const { return horizon_s_; }
  void reset();
  /// 100 ms: the beam latency the clinics configure by default.
  static constexpr double kDefaultPredictionHorizonS = 0.1;

 private:
  void makePredictor();
  BreathingAnalyzer analyzer_;
  GateController gate_;
  double horizon_s_;
  std::unique_ptr<MotionPredictor> predictor_;
  bool reliable_ = false;
};

}  // namespace tofgate
