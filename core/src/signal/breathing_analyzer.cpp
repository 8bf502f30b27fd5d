#include "tofgate/signal/breathing_analyzer.h"

#include <algorithm>

namespace tofgate {

namespace {
constexpr double kTwoPi = 6.283185307179586;
constexpr double kPi = 3.141592653589793;  // also used by phaseDifference

void pushCapped(std::deque<double>& d, double v, int cap) {
  d.push_back(v);
  while (static_cast<int>(d.size()) > cap) d.pop_front();
}
double medianOfDeque(const std::deque<double>& d) { return medianOf({d.begin(), d.end()}); }
double cvOf(const std::deque<double>& d) {
  if (d.size() < 2) return NAN;
  std::vector<double> v(d.begin(), d.end());
  const double m = meanOf(v);
  return m != 0 ? stddevOf(v) / std::fabs(m) : NAN;
}
}  // namespace

double wrapPhase(double a) {
  double w = std::fmod(a, kTwoPi);
  if (w < 0) w += kTwoPi;
  return w >= kTwoPi ? 0.0 : w;
}

double phaseDifference(double a, double b) {
  double d = std::fmod(a - b, kTwoPi);
  if (d <= -kPi) d += kTwoPi;
  if (d > kPi) d -= kTwoPi;
  return d;
}

BreathingAnalyzer::BreathingAnalyzer(BreathingAnalyzerParams p) : p_(p) {}

void BreathingAnalyzer::reset() { *this = BreathingAnalyzer(p_); }

void BreathingAnalyzer::resetBaselineReference() {
  st_.baseline_reference_mm = st_.end_exhale_mm;
  st_.baseline_drift_mm = std::isfinite(st_.end_exhale_mm) ? 0.0 : NAN;
  st_.baseline_alarm = false;
}

void BreathingAnalyzer::restartDetector() {
  mode_ = Mode::Unknown;
  max_v_ = -INFINITY;
  min_v_ = INFINITY;
  max_t_ = min_t_ = NAN;
  last_event_ = BreathEvent::None;
  last_event_t_ = last_ee_t_ = last_ei_t_ = NAN;
  last_ee_v_ = last_ei_v_ = NAN;
  ee_since_restart_ = ei_since_restart_ = 0;
  window_.clear();
  window_sum_ = 0;
  startup_.clear();
  seg_.clear();
}

void BreathingAnalyzer::restart() {
  restartDetector();
  amplitudes_.clear();
  restart_t_ = NAN;
  last_valid_t_ = NAN;
  st_.settled = false;
}

double BreathingAnalyzer::startupRange() const {
  double lo = INFINITY, hi = -INFINITY;
  for (auto& s : startup_) {
    lo = std::min(lo, s.second);
    hi = std::max(hi, s.second);
  }
  return startup_.empty() ? 0.0 : hi - lo;
}

double BreathingAnalyzer::hysteresis() const {
  double amp = medianOfDeque(amplitudes_);
  if (!std::isfinite(amp) && !startup_.empty()) amp = startupRange();
  return std::max(p_.min_hysteresis_mm, std::isfinite(amp) ? p_.hysteresis_fraction * amp : 0.0);
}

double BreathingAnalyzer::extremeCentre(double t_ext, double v_ext, double band) {
  // The extreme's time is the centre of the contiguous run of samples within `band` of the
  // extreme value around it: a flat end-exhale dwell has a well-defined centre but a
  // noise-driven argmin. The samples before the extreme are then dropped from the segment.
  size_t k = 0;
  while (k + 1 < seg_.size() && seg_[k].first < t_ext) ++k;
  size_t a = k, b = k;
  while (a > 0 && std::fabs(seg_[a - 1].second - v_ext) <= band) --a;
  while (b + 1 < seg_.size() && std::fabs(seg_[b + 1].second - v_ext) <= band) ++b;
  const double centre = seg_.empty() ? t_ext : 0.5 * (seg_[a].first + seg_[b].first);
  while (!seg_.empty() && seg_.front().first < t_ext) seg_.pop_front();
  return centre;
}

void BreathingAnalyzer::recordEvent(BreathEvent e, double t, double v) {
  st_.event = e;
  st_.event_t_s = t;
  st_.event_value_mm = v;
  if (e == BreathEvent::EndExhale) {
    if (std::isfinite(last_ee_t_)) pushCapped(periods_, t - last_ee_t_, p_.history);
    if (std::isfinite(last_ei_t_) && last_event_ == BreathEvent::EndInhale) {
      pushCapped(exhale_s_, t - last_ei_t_, p_.history);
      pushCapped(amplitudes_, last_ei_v_ - v, p_.history);
    }
    pushCapped(ee_levels_, v, p_.history > 3 ? 3 : p_.history);
    last_ee_t_ = t;
    last_ee_v_ = v;
    ++ee_since_restart_;
    ++st_.breaths;
  } else {
    if (std::isfinite(last_ei_t_)) pushCapped(periods_, t - last_ei_t_, p_.history);
    if (std::isfinite(last_ee_t_) && last_event_ == BreathEvent::EndExhale) {
      pushCapped(inhale_s_, t - last_ee_t_, p_.history);
      pushCapped(amplitudes_, v - last_ee_v_, p_.history);
    }
    pushCapped(ei_levels_, v, 3);
    last_ei_t_ = t;
    last_ei_v_ = v;
    ++ei_since_restart_;
  }
  last_event_ = e;
  last_event_t_ = t;
  updateSummary();
}

void BreathingAnalyzer::updateSummary() {
  // The summary figures change only with an event: computed here, not on every sample.
  st_.period_s = medianOfDeque(periods_);
  st_.amplitude_mm = medianOfDeque(amplitudes_);
  st_.period_cv = cvOf(periods_);
  st_.amplitude_cv = cvOf(amplitudes_);
  const double tin = medianOfDeque(inhale_s_), tex = medianOfDeque(exhale_s_);
  st_.inhale_fraction = tin / (tin + tex);
  st_.end_exhale_mm = medianOfDeque(ee_levels_);
  st_.end_inhale_mm = medianOfDeque(ei_levels_);
  const bool was_settled = st_.settled;
  st_.settled = ee_since_restart_ >= 2 && ei_since_restart_ >= 2 && std::isfinite(tin) && std::isfinite(tex);
  if (st_.settled && !was_settled && !std::isfinite(st_.baseline_reference_mm)) resetBaselineReference();
  if (std::isfinite(st_.baseline_reference_mm) && std::isfinite(st_.end_exhale_mm)) {
    st_.baseline_drift_mm = st_.end_exhale_mm - st_.baseline_reference_mm;
    st_.baseline_alarm = std::fabs(st_.baseline_drift_mm) > p_.baseline_tolerance_mm;
  }
}

const BreathingState& BreathingAnalyzer::update(double t, double v) {
  st_.t_s = t;
  st_.value_mm = v;
  st_.event = BreathEvent::None;
  st_.event_t_s = st_.event_value_mm = NAN;
  st_.valid = std::isfinite(v) && std::isfinite(t);
  if (std::isfinite(last_valid_t_) && (t - last_valid_t_ > p_.max_gap_s || t < last_valid_t_)) {
    // After a gap (camera unplugged, patient out of view) the breathing may be another one:
    // the amplitude scale of the hysteresis is re-learnt from the new data, as at the start.
    // (Kept, it held the detector: 25 % of the old 8 mm is more than a new 2 mm breath
    // travels, and the analysis never settled again.) The baseline reference is kept: a
    // patient who moved while the camera was away must still raise the drift alarm.
    restartDetector();
    amplitudes_.clear();
    restart_t_ = t;
    st_.settled = false;
  }
  if (!st_.valid) {
    st_.filtered_mm = NAN;
    st_.phase_rad = NAN;
    return st_;
  }
  last_valid_t_ = t;
  if (!std::isfinite(restart_t_)) restart_t_ = t;

  // Causal moving average over the last filter_window_s.
  window_.emplace_back(t, v);
  window_sum_ += v;
  while (window_.size() > 1 && t - window_.front().first > p_.filter_window_s) {
    window_sum_ -= window_.front().second;
    window_.pop_front();
  }
  const double y = window_sum_ / window_.size();
  const double delay = 0.5 * (t - window_.front().first);
  st_.filtered_mm = y;
  startup_.emplace_back(t, y);
  while (!startup_.empty() && t - startup_.front().first > p_.startup_window_s) startup_.pop_front();

  // Turning points with hysteresis.
  double h = hysteresis();
  // Without any extreme for two predicted periods (at least half the startup window), while
  // the last startup_window_s moved less than 2 h, the learnt scale is too large for the
  // present breathing (it became shallower) or there is no breathing (a breath-hold): it is
  // re-learnt from the recent range, so that detection resumes within a breath or two.
  const double since_event = t - (std::isfinite(last_event_t_) ? last_event_t_ : restart_t_);
  const double stale_s = std::max(0.5 * p_.startup_window_s, std::isfinite(st_.period_s) ? 2 * st_.period_s : 0.0);
  if (!amplitudes_.empty() && since_event > stale_s) {
    if (startupRange() < 2 * h) {
      amplitudes_.clear();
      ++st_.scale_relearned;
      h = hysteresis();
    }
  }
  if (y > max_v_) {
    max_v_ = y;
    max_t_ = t;
  }
  if (y < min_v_) {
    min_v_ = y;
    min_t_ = t;
  }
  // Shortest accepted half cycle: a fixed floor, or a fraction of the recent period (a
  // double-humped breath must not count as two).
  const double min_half =
      std::max(p_.min_half_cycle_s, std::isfinite(st_.period_s) ? p_.min_half_cycle_fraction * st_.period_s : 0.0);
  auto longEnough = [&](double te) { return !std::isfinite(last_event_t_) || te - last_event_t_ >= min_half; };
  seg_.emplace_back(t, y);
  while (seg_.size() > 2 && t - seg_.front().first > 60.0) seg_.pop_front();
  if (mode_ != Mode::Falling && y < max_v_ - h && longEnough(max_t_ - delay)) {
    recordEvent(BreathEvent::EndInhale, extremeCentre(max_t_, max_v_, 0.4 * h) - delay, max_v_);
    mode_ = Mode::Falling;
    min_v_ = y;
    min_t_ = t;
  } else if (mode_ != Mode::Rising && y > min_v_ + h && longEnough(min_t_ - delay)) {
    recordEvent(BreathEvent::EndExhale, extremeCentre(min_t_, min_v_, 0.4 * h) - delay, min_v_);
    mode_ = Mode::Rising;
    max_v_ = y;
    max_t_ = t;
  }

  // Phase (RPM convention): linear in time from the last end-exhale at the predicted period.
  st_.phase_rad = NAN;
  if (st_.settled && std::isfinite(st_.period_s) && st_.period_s > 0) {
    const double since = t - last_ee_t_;
    if (since >= 0 && since < 2 * st_.period_s) st_.phase_rad = wrapPhase(kTwoPi * since / st_.period_s);
  }
  return st_;
}

}  // namespace tofgate
