#include "tofgate/gating/gate.h"
#include "tofgate/enum_names.h"

#include <algorithm>

namespace tofgate {

namespace {
constexpr double kTwoPi = 6.283185307179586;
}

namespace {
constexpr EnumName<GateMode> kGateModes[] = {{GateMode::Off, "off"},
                                             {GateMode::Amplitude, "amplitude"},
                                             {GateMode::AmplitudePercent, "amplitude-percent"},
                                             {GateMode::Phase, "phase"},
                                             {GateMode::BreathHold, "breath-hold"},
                                             {GateMode::AmplitudeBaseline, "amplitude-baseline"}};
static_assert(std::size(kGateModes) == static_cast<size_t>(GateMode::AmplitudeBaseline) + 1);
// Machine names (CSV, stream, logs) and operator texts of the reasons.
constexpr EnumName<GateReason> kGateReasonNames[] = {
    {GateReason::Open, "open"},
    {GateReason::Off, "gating-off"},
    {GateReason::SourceLost, "source-lost"},
    {GateReason::SourceStalled, "source-stalled"},
    {GateReason::FrameDropped, "frame-dropped"},
    {GateReason::RoiMissing, "roi-missing"},
    {GateReason::RoiEmpty, "roi-empty"},
    {GateReason::TooFewPoints, "too-few-points"},
    {GateReason::InvalidSample, "invalid-sample"},
    {GateReason::OutlierJump, "outlier-jump"},
    {GateReason::NotSettled, "not-settled"},
    {GateReason::OutsideWindow, "outside-window"},
    {GateReason::Reopening, "reopening"},
    {GateReason::HoldTooLong, "hold-too-long"},
    {GateReason::MarkerOutOfView, "marker-out-of-view"},
    {GateReason::TrackerLost, "tracker-lost"},
    {GateReason::TrackerStale, "tracker-stale"},
    {GateReason::SourcePaused, "source-paused"},
    {GateReason::ClockJump, "clock-jump"},
    {GateReason::PredictionUnreliable, "prediction-unreliable"},
    {GateReason::PositionOutOfTolerance, "position-out-of-tolerance"},
    {GateReason::SurfaceNotMatched, "surface-not-matched"},
};
constexpr EnumName<GateReason> kGateReasonTexts[] = {
    {GateReason::Open, "beam enabled"},
    {GateReason::Off, "gating not configured"},
    {GateReason::SourceLost, "camera lost"},
    {GateReason::SourceStalled, "camera stalled (no frames)"},
    {GateReason::FrameDropped, "frame dropped"},
    {GateReason::RoiMissing, "gating ROI not found"},
    {GateReason::RoiEmpty, "gating ROI empty"},
    {GateReason::TooFewPoints, "too few points in the gating ROI"},
    {GateReason::InvalidSample, "no valid signal"},
    {GateReason::OutlierJump, "signal jump (outlier)"},
    {GateReason::NotSettled, "breathing analysis settling"},
    {GateReason::OutsideWindow, "signal outside the gating window"},
    {GateReason::Reopening, "re-entering the window (hysteresis)"},
    {GateReason::HoldTooLong, "breath-hold longer than allowed"},
    {GateReason::MarkerOutOfView, "gating marker out of view"},
    {GateReason::TrackerLost, "tracker lost"},
    {GateReason::TrackerStale, "tracker stale (no recent sample)"},
    {GateReason::SourcePaused, "playback paused"},
    {GateReason::ClockJump, "camera clock jumped"},
    {GateReason::PredictionUnreliable, "prediction unreliable: gating on the measured signal"},
    {GateReason::PositionOutOfTolerance, "patient position out of tolerance"},
    {GateReason::SurfaceNotMatched, "surface does not match the reference"},
};
static_assert(std::size(kGateReasonNames) == static_cast<size_t>(GateReason::SurfaceNotMatched) + 1);
static_assert(std::size(kGateReasonTexts) == std::size(kGateReasonNames));
}  // namespace

const char* toString(GateMode m) { return enumName(kGateModes, m); }
bool parseGateMode(const std::string& s, GateMode* out) { return parseEnumName(kGateModes, s, out); }
const char* toString(GateReason r) { return enumName(kGateReasonNames, r); }
const char* describe(GateReason r) { return enumName(kGateReasonTexts, r); }

bool isFailSafe(GateReason r) {
  switch (r) {
    case GateReason::Open:
    case GateReason::OutsideWindow:
    case GateReason::Reopening:
    case GateReason::HoldTooLong:
    case GateReason::PredictionUnreliable: return false;  // a window decision, on the measured signal
    default: return true;
  }
}

GateController::GateController(GateConfig cfg) : cfg_(cfg) {}

void GateController::setConfig(const GateConfig& cfg) {
  cfg_ = cfg;
  closed_since_ = NAN;
  hold_start_ = NAN;
  hold_expired_ = false;
  open_time_ = total_time_ = 0;
  last_.open = false;
}

void GateController::reset() { *this = GateController(cfg_); }

bool GateController::windowFor(const BreathingState& a, double* lo, double* hi) const {
  switch (cfg_.mode) {
    case GateMode::Amplitude:
      *lo = std::min(cfg_.low, cfg_.high);
      *hi = std::max(cfg_.low, cfg_.high);
      return true;
    case GateMode::AmplitudePercent: {
      if (!std::isfinite(a.end_exhale_mm) || !std::isfinite(a.end_inhale_mm)) return false;
      // 0 % and below / 100 % and above are open-ended: a deeper exhale than usual is still
      // "at end-exhale" (and the noise around the median level must not chatter the gate).
      const double range = a.end_inhale_mm - a.end_exhale_mm;
      const double pl = std::min(cfg_.low, cfg_.high), ph = std::max(cfg_.low, cfg_.high);
      *lo = pl <= 0 ? -INFINITY : a.end_exhale_mm + pl / 100.0 * range;
      *hi = ph >= 100 ? INFINITY : a.end_exhale_mm + ph / 100.0 * range;
      return true;
    }
    case GateMode::AmplitudeBaseline:
      if (!std::isfinite(a.baseline_reference_mm)) return false;
      *lo = a.baseline_reference_mm + std::min(cfg_.low, cfg_.high);
      *hi = a.baseline_reference_mm + std::max(cfg_.low, cfg_.high);
      return true;
    case GateMode::BreathHold:
      *lo = cfg_.low - std::fabs(cfg_.high);
      *hi = cfg_.low + std::fabs(cfg_.high);
      return true;
    default: return false;
  }
}

GateDecision GateController::update(const GateInput& in, const BreathingState& a) {
  GateDecision d;
  d.t_s = in.t_s;
  const double dt = std::isfinite(prev_t_) ? in.t_s - prev_t_ : NAN;
  if (std::isfinite(dt) && dt > 0 && !in.source_paused && !paused_before_) {
    total_time_ += dt;
    if (last_.open) open_time_ += dt;
  }
  bool gap = false;
  if (std::isfinite(dt) && dt > 0) {
    if (std::isfinite(median_dt_) && dt > 1.8 * median_dt_) gap = true;
    // Slow running estimate of the usual spacing; a gap does not inflate it much.
    median_dt_ = !std::isfinite(median_dt_) ? dt : median_dt_ + 0.05 * (std::min(dt, 2 * median_dt_) - median_dt_);
  }
  const bool value_ok = std::isfinite(in.value_mm);
  bool jump = false;
  if (value_ok && std::isfinite(prev_v_) && std::isfinite(dt) && dt > 0)
    jump = std::fabs(in.value_mm - prev_v_) > cfg_.max_jump_mm + cfg_.max_speed_mm_s * dt;
  if (jump) quarantine_until_ = in.t_s + cfg_.outlier_quarantine_s;
  if (std::isfinite(in.t_s)) prev_t_ = in.t_s;
  prev_v_ = value_ok ? in.value_mm : NAN;

  double lo = NAN, hi = NAN;
  const bool have_window = windowFor(a, &lo, &hi);
  d.window_low_mm = lo;
  d.window_high_mm = hi;

  GateReason r = GateReason::Open;
  if (cfg_.mode == GateMode::Off) r = GateReason::Off;
  else if (in.source_paused) r = GateReason::SourcePaused;
  else if (in.source_lost) r = GateReason::SourceLost;
  else if (in.source_stalled) r = GateReason::SourceStalled;
  else if (in.clock_jump) r = GateReason::ClockJump;
  else if (in.frame_dropped || gap) r = GateReason::FrameDropped;
  else if (!in.roi_present) r = GateReason::RoiMissing;
  else if (in.roi_points == 0) r = GateReason::RoiEmpty;
  else if (in.roi_points < cfg_.min_roi_points) r = GateReason::TooFewPoints;
  else if (in.tracker_fault != GateReason::Open) r = in.tracker_fault;
  else if (!value_ok) r = GateReason::InvalidSample;
  else if (jump || in.t_s < quarantine_until_) r = GateReason::OutlierJump;
  else if ((cfg_.require_settled || cfg_.mode == GateMode::Phase || cfg_.mode == GateMode::AmplitudePercent) &&
           !a.settled)
    r = GateReason::NotSettled;
  else if (cfg_.mode != GateMode::Phase && !have_window) r = GateReason::NotSettled;

  // The window is tested on the predicted value (phase) when the channel gives one.
  const double wv = std::isfinite(in.window_value_mm) ? in.window_value_mm : in.value_mm;
  const double wphase = std::isfinite(in.window_phase_rad) ? in.window_phase_rad : a.phase_rad;
  d.predicted_mm = in.predicted_mm;
  d.predicting = cfg_.predict;
  d.prediction_horizon_s = in.prediction_horizon_s;
  d.on_prediction = std::isfinite(in.window_value_mm) || std::isfinite(in.window_phase_rad);
  if (r == GateReason::Open) {
    // Window test; margin = how far inside the window the sample is (negative: outside).
    double margin, hyst;
    if (cfg_.mode == GateMode::Phase) {
      if (!std::isfinite(wphase)) {
        r = GateReason::NotSettled;
        margin = hyst = 0;
      } else {
        const double from = wrapPhase(cfg_.low), to = wrapPhase(cfg_.high);
        const double width = wrapPhase(to - from);
        const double into = wrapPhase(wphase - from);
        margin = into <= width ? std::min(into, width - into) : -1.0;
        hyst = std::min(cfg_.hysteresis_rad, width / 4);
      }
    } else {
      margin = std::min(wv - lo, hi - wv);
      hyst = cfg_.mode == GateMode::AmplitudePercent
                 ? cfg_.hysteresis_percent / 100.0 * (a.end_inhale_mm - a.end_exhale_mm)
                 : cfg_.hysteresis_mm;
      hyst = std::min(std::fabs(hyst), (hi - lo) / 4);
    }
    if (r == GateReason::Open) {
      if (margin < 0) r = GateReason::OutsideWindow;
      else if (!last_.open) {
        const bool dwell_ok = !std::isfinite(closed_since_) || in.t_s - closed_since_ >= cfg_.min_dwell_s;
        if (margin < hyst || !dwell_ok) r = GateReason::Reopening;
      }
    }
  }

  // Breath-hold timer: runs while the value is inside the window.
  if (cfg_.mode == GateMode::BreathHold) {
    const bool inside = value_ok && wv >= lo && wv <= hi;
    if (!inside) {
      hold_start_ = NAN;
      hold_expired_ = false;
    } else if (!std::isfinite(hold_start_)) {
      hold_start_ = in.t_s;
    }
    d.hold_s = std::isfinite(hold_start_) ? in.t_s - hold_start_ : 0;
    if (d.hold_s > cfg_.max_hold_s) hold_expired_ = true;
    if (hold_expired_ && (r == GateReason::Open || r == GateReason::Reopening)) r = GateReason::HoldTooLong;
  }

  if (in.prediction_unreliable && (r == GateReason::OutsideWindow || r == GateReason::Reopening))
    r = GateReason::PredictionUnreliable;
  d.reason = r;
  d.open = r == GateReason::Open;
  if (!d.open && (last_.open || !std::isfinite(closed_since_))) closed_since_ = in.t_s;
  d.duty_cycle = total_time_ > 0 ? open_time_ / total_time_ : NAN;
  paused_before_ = in.source_paused;
  last_ = d;
  return d;
}

PredictionParams gatePredictionParams(double horizon_s) {
  PredictionParams p;
  p.method = PredictionMethod::Ensemble;  // ready after ~5 s (auto would need its training minute)
  p.horizon_s = std::min(horizon_s, 10.0);
  p.grid_s = 0.04;  // the frame rates of ToF cameras (25-30 fps)
  return p;
}

GatingChannel::GatingChannel(GateConfig gate, BreathingAnalyzerParams analysis, double prediction_horizon_s)
    : analyzer_(analysis), gate_(gate), horizon_s_(prediction_horizon_s) {
  makePredictor();
}

void GatingChannel::makePredictor() {
  reliable_ = false;
  if (!gate_.config().predict || !(horizon_s_ > 0)) {
    predictor_.reset();
    return;
  }
  predictor_ = std::make_unique<MotionPredictor>(1, gatePredictionParams(horizon_s_));
}

void GatingChannel::setConfig(const GateConfig& cfg) {
  const bool predictor_changes = cfg.predict != gate_.config().predict;
  gate_.setConfig(cfg);
  if (predictor_changes) makePredictor();
}

void GatingChannel::setPredictionHorizon(double s) {
  if (s == horizon_s_) return;
  horizon_s_ = s;
  makePredictor();
}

GateDecision GatingChannel::update(const GateInput& in) {
  const bool usable = !in.source_lost && !in.source_stalled && !in.source_paused && in.roi_present;
  if (in.clock_jump) {
    analyzer_.restart();  // the time base changed: as after a gap
    if (predictor_) predictor_->reset();
  }
  const BreathingState& a = usable ? analyzer_.update(in.t_s, in.value_mm) : analyzer_.state();
  if (!predictor_) return gate_.update(in, a);
  GateInput g = in;
  double pred = NAN;
  const bool sample = usable && std::isfinite(in.value_mm) && std::isfinite(in.t_s);
  if (sample) predictor_->add(in.t_s, &in.value_mm);
  if (sample && predictor_->predict(&pred)) {
    const double err = predictor_->recentRmsError();
    const double limit = gate_.config().predict_max_error_mm;
    reliable_ = std::isfinite(err) && (reliable_ ? err <= limit : err <= 0.8 * limit);
  } else {
    reliable_ = false;
  }
  g.predicted_mm = pred;
  g.prediction_horizon_s = horizon_s_;
  g.prediction_unreliable = !reliable_;
  if (reliable_) {
    g.window_value_mm = pred;
    // The phase advances by the horizon at the current breathing rate.
    if (std::isfinite(a.phase_rad) && std::isfinite(a.period_s) && a.period_s > 0)
      g.window_phase_rad = wrapPhase(a.phase_rad + kTwoPi * horizon_s_ / a.period_s);
  }
  return gate_.update(g, a);
}

void GatingChannel::reset() {
  analyzer_.reset();
  gate_.reset();
  makePredictor();
}

}  // namespace tofgate
