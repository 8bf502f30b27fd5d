#include "tofgate/session/gating_session.h"

#include <algorithm>
#include <cmath>

#include "tofgate/gating/gate_json.h"
#include "tofgate/numbers.h"

namespace tofgate {

std::string gateWindowText(const GateConfig& c) {
  auto f = [](double v, int d) { return formatFixed(v, d); };
  auto sf = [&](double v) { return (v >= 0 ? "+" : "") + f(v, 1); };
  switch (c.mode) {
    case GateMode::Amplitude: return f(c.low, 1) + "-" + f(c.high, 1) + " mm";
    case GateMode::AmplitudePercent: return f(c.low, 0) + "-" + f(c.high, 0) + " %";
    case GateMode::AmplitudeBaseline: return sf(c.low) + " .. " + sf(c.high) + " mm from end-exhale";
    case GateMode::Phase: return f(c.low, 2) + "-" + f(c.high, 2) + " rad";
    case GateMode::BreathHold: return "level " + f(c.low, 1) + " \u00b1 " + f(c.high, 1) + " mm";
    default: return {};
  }
}

double gateChannelNowMm(const EngineResult* r, const std::string& name) {
  if (!r) return NAN;
  if (const RoiSample* s = r->sample(name)) return s->m.valid ? s->m.height_mm : NAN;
  for (const MarkerValue& v : r->markers)
    if (v.tool + "_ap" == name) return v.valid && v.has_channels ? v.ap_mm : NAN;
  return NAN;
}

bool isMarkerChannel(const std::string& n) { return n.size() > 3 && n.compare(n.size() - 3, 3, "_ap") == 0; }

namespace {
bool contains(const std::vector<std::string>& v, const std::string& s) {
  return std::find(v.begin(), v.end(), s) != v.end();
}
}  // namespace

GatingSession::GatingSession(std::map<std::string, GateConfig> settings) : settings_(std::move(settings)) {
  if (settings_.empty()) settings_ = defaultGateSettings();
  // A marker channel still gated from the last session is listed (it holds the beam until its
  // tracker is back or the operator switches it off).
  for (auto& [name, c] : settings_)
    if (c.mode != GateMode::Off && isMarkerChannel(name) && !contains(roi_names_, name))
      marker_channels_.push_back(name);
}

GateConfig GatingSession::config(const std::string& channel) const {
  auto it = settings_.find(channel);
  return it != settings_.end() ? it->second : GateConfig{};
}

std::vector<std::string> GatingSession::channels() const {
  std::vector<std::string> all = roi_names_;
  all.insert(all.end(), marker_channels_.begin(), marker_channels_.end());
  return all;
}

bool GatingSession::set(const std::string& channel, const GateConfig& c) {
  settings_[channel] = c;
  if (contains(roi_names_, channel) || contains(marker_channels_, channel)) return false;
  (isMarkerChannel(channel) ? marker_channels_ : roi_names_).push_back(channel);
  return true;
}

bool GatingSession::setRoiNames(std::vector<std::string> names) {
  if (names.empty()) names = {"abdomen", "thorax"};
  if (names == roi_names_) return false;
  roi_names_ = std::move(names);
  return true;
}

bool GatingSession::noteChannels(const EngineResult& r) {
  if (r.has_tracker) {
    bool added = false;
    for (const MarkerValue& v : r.markers) {
      if (!v.has_channels) continue;  // no calibration or table yet: no AP to gate on
      const std::string name = v.tool + "_ap";
      if (contains(marker_channels_, name)) continue;
      marker_channels_.push_back(name);
      added = true;
    }
    return added;
  }
  if (marker_channels_.empty()) return false;
  // The tracker went: its channels leave the list, except those still gated.
  std::vector<std::string> keep;
  for (const std::string& m : marker_channels_)
    if (config(m).mode != GateMode::Off) keep.push_back(m);
  const bool changed = keep.size() != marker_channels_.size();
  marker_channels_ = std::move(keep);
  return changed;
}

void GatingSession::rememberTyped(const std::string& channel, GateMode mode, double low, double high) {
  typed_[{channel, mode}] = {low, high};
}

std::pair<double, double> GatingSession::limitsFor(const std::string& channel, GateMode mode,
                                                   const EngineResult* r) const {
  if (auto it = typed_.find({channel, mode}); it != typed_.end()) return it->second;
  if (auto it = settings_.find(channel); it != settings_.end() && it->second.mode == mode)
    return {it->second.low, it->second.high};
  // A first window in this mode's own units, from the channel's current breathing where needed.
  const RoiGating* g = r ? r->gatingFor(channel) : nullptr;
  const double ex = g ? g->analysis.end_exhale_mm : NAN, amp = g ? g->analysis.amplitude_mm : NAN;
  const double now = gateChannelNowMm(r, channel);
  switch (mode) {
    case GateMode::Amplitude:
      if (std::isfinite(ex) && std::isfinite(amp)) return {ex - 0.5, ex + 0.3 * amp};
      if (std::isfinite(now)) return {now - 1.0, now + 1.0};
      return {0.0, 0.0};
    case GateMode::BreathHold: return {std::isfinite(now) ? now : 0.0, 2.0};
    case GateMode::Phase: return {0.0, 1.26};
    case GateMode::AmplitudePercent: return {0.0, 30.0};
    case GateMode::AmplitudeBaseline: return {-0.5, std::isfinite(amp) ? std::max(1.0, 0.3 * amp) : 3.0};
    default: return {0.0, 0.0};
  }
}

std::string GatingSession::refusal(const std::string& channel, const GateConfig& c, const EngineResult* r) {
  if (c.mode == GateMode::BreathHold && c.high <= 0) return "breath-hold needs a tolerance > 0 mm";
  if ((c.mode == GateMode::Amplitude || c.mode == GateMode::AmplitudePercent ||
       c.mode == GateMode::AmplitudeBaseline) &&
      !(c.high > c.low))
    return "the window's high (" + formatGeneral(c.high, 6) + ") must be above its low (" + formatGeneral(c.low, 6) +
           ")";
  if (c.mode != GateMode::Amplitude && c.mode != GateMode::BreathHold && c.mode != GateMode::AmplitudeBaseline)
    return {};
  // In the signal's millimetres: the window must overlap what the channel has recently done.
  // Without a signal there is nothing to check against.
  const RoiGating* g = r ? r->gatingFor(channel) : nullptr;
  double lo = INFINITY, hi = -INFINITY;
  for (double v :
       {g ? g->analysis.end_exhale_mm : NAN, g ? g->analysis.end_inhale_mm : NAN, gateChannelNowMm(r, channel)})
    if (std::isfinite(v)) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  if (!(hi >= lo)) return {};
  const double amp = g && std::isfinite(g->analysis.amplitude_mm) ? g->analysis.amplitude_mm : 0.0;
  const double margin = std::max(5.0, amp);
  // Baseline-relative: in heights from the end-exhale reference (when there is one yet).
  const double ref = c.mode == GateMode::AmplitudeBaseline ? (g ? g->analysis.baseline_reference_mm : NAN) : 0.0;
  if (!std::isfinite(ref)) return {};
  const double wlo = ref + (c.mode == GateMode::BreathHold ? c.low - c.high : c.low);
  const double whi = ref + (c.mode == GateMode::BreathHold ? c.low + c.high : c.high);
  if (whi < lo - margin || wlo > hi + margin)
    return "the window " + formatFixed(wlo, 1) + " .. " + formatFixed(whi, 1) + " mm is out of reach of " + channel +
           "'s signal (" + formatFixed(lo, 1) + " .. " + formatFixed(hi, 1) + " mm lately)";
  return {};
}

bool GatingSession::edited(const std::string& channel, const GateConfig& shown, double tol) const {
  const GateConfig c = config(channel);
  auto differs = [tol](double a, double b) { return std::fabs(a - b) > tol; };
  return shown.mode != c.mode ||
         (shown.mode != GateMode::Off && (differs(shown.low, c.low) || differs(shown.high, c.high))) ||
         (shown.mode == GateMode::BreathHold && differs(shown.max_hold_s, c.max_hold_s)) ||
         (shown.mode != GateMode::Off && shown.predict != c.predict);
}

}  // namespace tofgate
