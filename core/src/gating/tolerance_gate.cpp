#include "tofgate/gating/tolerance_gate.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "tofgate/setup/motion_monitor.h"

namespace tofgate {

namespace {

struct Preset {
  const char* name;
  double mm, deg, mag;
};
constexpr Preset kPresets[] = {{"default", 3, 2, 3},   {"thorax", 3, 2, 3}, {"cranial-srs", 1, 1, 1},
                               {"head-neck", 2, 2, 2}, {"breast", 5, 3, 5}, {"abdomen-pelvis", 3, 2, 5},
                               {"extremity", 5, 3, 5}};

}  // namespace

std::vector<std::string> toleranceSites() {
  std::vector<std::string> v;
  for (auto& p : kPresets) v.push_back(p.name);
  return v;
}

ToleranceConfig tolerancePreset(const std::string& site) {
  for (auto& p : kPresets)
    if (site == p.name) {
      ToleranceConfig c;
      c.enabled = true;
      c.lat_mm = c.long_mm = c.vert_mm = p.mm;
      c.pitch_deg = c.roll_deg = c.yaw_deg = p.deg;
      c.mag_mm = p.mag;
      c.site = p.name;
      return c;
    }
  std::string list;
  for (auto& p : kPresets) list += std::string(list.empty() ? "" : ", ") + p.name;
  throw std::invalid_argument("unknown treatment site '" + site + "' (the presets: " + list + ")");
}

void ToleranceGate::setConfig(const ToleranceConfig& cfg) {
  cfg_ = cfg;
  open_ = false;
  inside_since_ = NAN;
}

void ToleranceGate::reset() {
  open_ = false;
  inside_since_ = NAN;
  last_t_ = NAN;
  open_s_ = span_s_ = 0;
  hold_start_ = hold_last_ = NAN;
  holds_ = BreathHoldStats{};
}

namespace {

/// One breath hold of len s into the statistics.
void addHold(BreathHoldStats& h, double len) {
  ++h.holds;
  h.total_s += len;
  h.longest_s = std::isfinite(h.longest_s) ? std::max(h.longest_s, len) : len;
  h.shortest_s = std::isfinite(h.shortest_s) ? std::min(h.shortest_s, len) : len;
}

}  // namespace

void ToleranceGate::trackHold(double t_s, bool in_window) {
  if (!cfg_.dibh) return;
  if (in_window) {
    if (!std::isfinite(hold_start_)) hold_start_ = t_s;
    hold_last_ = t_s;
    return;
  }
  if (!std::isfinite(hold_start_)) return;
  // Until this frame, the first one outside - unless it comes late (a stall, a lost source): then
  // until the last frame seen inside.
  const double len = (t_s - hold_last_ <= 0.5 ? t_s : hold_last_) - hold_start_;
  if (len >= cfg_.min_hold_s - 1e-9) addHold(holds_, len);
  hold_start_ = hold_last_ = NAN;
}

BreathHoldStats ToleranceGate::holdStats() const {
  BreathHoldStats h = holds_;
  if (std::isfinite(hold_start_) && hold_last_ - hold_start_ >= cfg_.min_hold_s - 1e-9) {
    h.current_s = hold_last_ - hold_start_;
    addHold(h, h.current_s);
  }
  return h;
}

void ToleranceGate::account(double t_s, bool open, bool counts) {
  if (std::isfinite(last_t_) && t_s > last_t_ && counts) {
    span_s_ += t_s - last_t_;
    if (open_) open_s_ += t_s - last_t_;  // the state held since the last decision
  }
  last_t_ = t_s;
  open_ = open;
}

ToleranceDecision ToleranceGate::close(double t_s, GateReason why, const std::string& channel, double value,
                                       bool counts) {
  account(t_s, false, counts);
  inside_since_ = NAN;
  ToleranceDecision d;
  d.open = false;
  d.reason = why;
  d.channel = channel;
  d.value = value;
  d.duty_cycle = span_s_ > 0 ? open_s_ / span_s_ : NAN;
  d.breath_holds = holdStats();
  return d;
}

ToleranceDecision ToleranceGate::noFrame(double t_s, bool lost, bool paused) {
  trackHold(t_s, false);
  return close(t_s,
               lost     ? GateReason::SourceLost
               : paused ? GateReason::SourcePaused
                        : GateReason::SourceStalled,
               "dev", NAN, !paused);
}

ToleranceDecision ToleranceGate::update(double t_s, const setup::DeviationSample* s, bool source_lost,
                                        bool frame_dropped, bool clock_jump) {
  // DIBH: the breath holds, on the monitored vertical deviation (a frame without a valid one
  // ends a hold: the patient is not known to hold).
  trackHold(t_s, !source_lost && !clock_jump && s && s->valid && s->deviation.vert_mm >= cfg_.dibh_low_mm &&
                     s->deviation.vert_mm <= cfg_.dibh_high_mm);
  if (source_lost) return close(t_s, GateReason::SourceLost, "dev", NAN);
  if (clock_jump) return close(t_s, GateReason::ClockJump, "dev", NAN);
  if (frame_dropped) return close(t_s, GateReason::FrameDropped, "dev", NAN);
  if (!s || s->state == setup::MonitorState::Starting || s->state == setup::MonitorState::NotMatched) {
    ToleranceDecision d = close(t_s, GateReason::SurfaceNotMatched, "dev", s ? s->rms_mm : NAN);
    d.message = s ? s->message : "no reference surface";
    return d;
  }
  if (!s->valid) {
    ToleranceDecision d = close(t_s, GateReason::NotSettled, "dev", NAN);
    d.message = s->message;
    return d;
  }
  // The filtered deviation; in a frame flagged as a possible movement (DeviationSample::jump)
  // this frame's own measurement as well.
  for (int pass = 0; pass < (s->jump ? 2 : 1); ++pass) {
    const setup::Pose6& p = pass == 0 ? s->deviation : s->measured;
    const double mag =
        pass == 0 ? s->mag_mm : std::sqrt(p.lat_mm * p.lat_mm + p.long_mm * p.long_mm + p.vert_mm * p.vert_mm);
    struct Axis {
      const char* name;
      double value, tol;
    };
    const Axis axes[] = {{"dev_lat", p.lat_mm, cfg_.lat_mm},
                         {"dev_long", p.long_mm, cfg_.long_mm},
                         {"dev_vert", p.vert_mm, cfg_.vert_mm},
                         {"dev_pitch", p.pitch_deg, cfg_.pitch_deg},
                         {"dev_roll", p.roll_deg, cfg_.roll_deg},
                         {"dev_yaw", p.yaw_deg, cfg_.yaw_deg},
                         {"dev_mag", mag, cfg_.mag_mm}};
    for (const Axis& a : axes) {
      const bool vert = std::string(a.name) == "dev_vert";
      const bool out = vert && cfg_.dibh ? !(a.value >= cfg_.dibh_low_mm && a.value <= cfg_.dibh_high_mm)
                                         : !(std::fabs(a.value) <= a.tol);
      if (out) return close(t_s, GateReason::PositionOutOfTolerance, a.name, a.value);
    }
  }
  const setup::Pose6& p = s->deviation;
  // Inside every tolerance: open after dwell_s inside.
  if (!std::isfinite(inside_since_)) inside_since_ = t_s;
  const bool open = open_ || t_s - inside_since_ >= cfg_.dwell_s - 1e-9;
  account(t_s, open, true);
  ToleranceDecision d;
  d.open = open;
  d.reason = open ? GateReason::Open : GateReason::Reopening;
  d.channel = cfg_.dibh ? "dev_vert" : "dev_mag";
  d.value = cfg_.dibh ? p.vert_mm : s->mag_mm;
  d.duty_cycle = span_s_ > 0 ? open_s_ / span_s_ : NAN;
  d.breath_holds = holdStats();
  return d;
}

}  // namespace tofgate
