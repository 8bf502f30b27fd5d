#include "tofgate/gating/gating_stage.h"

#include "tofgate/engine/pipeline.h"

namespace tofgate {

GatingStage::GatingStage() = default;

namespace {
bool sameGate(const GateConfig& a, const GateConfig& b) {
  return a.mode == b.mode && a.low == b.low && a.high == b.high && a.hysteresis_mm == b.hysteresis_mm &&
         a.hysteresis_percent == b.hysteresis_percent && a.hysteresis_rad == b.hysteresis_rad &&
         a.min_dwell_s == b.min_dwell_s && a.max_hold_s == b.max_hold_s && a.min_roi_points == b.min_roi_points &&
         a.max_jump_mm == b.max_jump_mm && a.max_speed_mm_s == b.max_speed_mm_s &&
         a.outlier_quarantine_s == b.outlier_quarantine_s && a.require_settled == b.require_settled &&
         a.predict == b.predict && a.predict_max_error_mm == b.predict_max_error_mm;
}
}  // namespace

void GatingStage::setSettings(const std::map<std::string, GateConfig>& s) {
  // Only a ROI whose settings changed restarts its gate (timers, duty cycle).
  for (auto& [name, ch] : channels_) {
    const GateConfig next = s.count(name) ? s.at(name) : GateConfig{};
    if (!sameGate(next, ch.gate().config())) ch.setConfig(next);
  }
  settings_ = s;
}

void GatingStage::setPredictionHorizon(double s) {
  if (s == horizon_s_) return;
  horizon_s_ = s;
  for (auto& [name, ch] : channels_) ch.setPredictionHorizon(s);
}

GatingChannel& GatingStage::channel(const std::string& name, const GateConfig& cfg) {
  return channels_.try_emplace(name, cfg, BreathingAnalyzerParams{}, horizon_s_).first->second;
}

void GatingStage::reset() {
  channels_.clear();
  roi_outlines_.clear();
  tol_.reset();
}

void GatingStage::setTolerances(const ToleranceConfig& t) { tol_.setConfig(t); }

namespace {
RoiGating toleranceGating(const ToleranceDecision& d) {
  RoiGating g;
  g.roi = d.channel;
  g.analysis.value_mm = d.value;
  g.gate.t_s = NAN;
  g.gate.open = d.open;
  g.gate.reason = d.reason;
  g.gate.duty_cycle = d.duty_cycle;
  g.gated = true;
  return g;
}
}  // namespace

void GatingStage::process(EngineResult& r, bool source_lost, bool frame_dropped, bool clock_jump) {
  r.gating.clear();
  // Gated ROIs that are not in this frame's ROI set still decide the beam: roi-missing.
  auto isMarkerChannel = [&](const std::string& name) {
    if (!r.has_tracker || name.size() < 4 || name.compare(name.size() - 3, 3, "_ap") != 0) return false;
    for (const MarkerValue& v : r.markers)
      if (v.tool + "_ap" == name) return true;
    return false;
  };
  for (auto& [name, cfg] : settings_) {
    if (cfg.mode == GateMode::Off || r.sample(name) || isMarkerChannel(name)) continue;
    auto& ch = channel(name, cfg);
    GateInput in;
    in.t_s = r.t_s;
    in.source_lost = source_lost;
    in.frame_dropped = frame_dropped;
    in.clock_jump = clock_jump;
    // A marker channel ("<tool>_ap") with no tracker, or whose tool the tracker does not
    // report: the tracker's own reason, not "ROI missing".
    if (name.size() > 3 && name.compare(name.size() - 3, 3, "_ap") == 0)
      in.tracker_fault = r.has_tracker ? GateReason::MarkerOutOfView : GateReason::TrackerLost;
    else in.roi_present = false;
    const GateDecision d = ch.update(in);
    r.gating.push_back(RoiGating{name, ch.analysis(), d, true});
  }
  for (const Roi& roi : r.rois) {
    auto it = roi_outlines_.find(roi.name);
    if (it == roi_outlines_.end()) {
      roi_outlines_.emplace(roi.name, roi.polygon);
    } else if (it->second != roi.polygon) {
      it->second = roi.polygon;
      auto ch = channels_.find(roi.name);
      if (ch != channels_.end()) ch->second.analyzer().reset();  // settles again on the new outline
    }
  }
  for (auto& s : r.samples) {
    auto cfg_it = settings_.find(s.name);
    const GateConfig cfg = cfg_it != settings_.end() ? cfg_it->second : GateConfig{};
    auto& ch = channel(s.name, cfg);
    GateInput in;
    in.t_s = r.t_s;
    in.value_mm = s.m.valid ? s.m.height_mm : NAN;
    in.source_lost = source_lost;
    in.frame_dropped = frame_dropped;
    in.clock_jump = clock_jump;
    in.roi_present = r.state == PipelineState::Tracking || s.m.valid || s.m.settling;
    in.roi_points = s.m.observed;
    const GateDecision d = ch.update(in);
    r.gating.push_back(RoiGating{s.name, ch.analysis(), d, cfg.mode != GateMode::Off});
  }
  // Marker channels (issue 14 §5): "<tool>_ap" gated like an ROI (RPM-style: a block on the
  // skin), with the tracker's own fail-safe reasons; only when configured.
  if (r.has_tracker) {
    const bool tracker_down = r.tracker.state == SourceState::Lost || r.tracker.state == SourceState::Error ||
                              r.tracker.state == SourceState::Closed || r.tracker.state == SourceState::Finished;
    for (const MarkerValue& v : r.markers) {
      const std::string name = v.tool + "_ap";
      auto cfg_it = settings_.find(name);
      if (cfg_it == settings_.end() || cfg_it->second.mode == GateMode::Off) continue;
      auto& ch = channel(name, cfg_it->second);
      GateInput in;
      in.t_s = r.t_s;
      in.value_mm = v.valid && v.has_channels ? v.ap_mm : NAN;
      in.source_lost = source_lost;
      in.frame_dropped = frame_dropped;
      in.clock_jump = clock_jump;
      if (tracker_down) in.tracker_fault = GateReason::TrackerLost;
      else if (!v.valid && v.reason.find("stale") != std::string::npos) in.tracker_fault = GateReason::TrackerStale;
      else if (!v.valid) in.tracker_fault = GateReason::MarkerOutOfView;
      r.gating.push_back(RoiGating{name, ch.analysis(), ch.update(in), true});
    }
  }
  if (tol_.config().enabled) {
    const ToleranceDecision d =
        tol_.update(r.t_s, r.deviation ? &*r.deviation : nullptr, source_lost, frame_dropped, clock_jump);
    r.tolerance = d;
    RoiGating g = toleranceGating(d);
    g.gate.t_s = r.t_s;
    r.gating.push_back(g);
  }
  decideBeam(r);
}

std::shared_ptr<EngineResult> GatingStage::noFrame(const EngineResult& last, double t_s, bool lost, bool paused) {
  auto r = std::make_shared<EngineResult>(last);
  r->t_s = t_s;
  r->frameless = true;
  r->latency_ms = NAN;
  r->gate_latency_ms = NAN;
  r->gating.clear();
  for (auto& [name, ch] : channels_) {
    GateInput in;
    in.t_s = t_s;
    in.source_lost = lost;
    in.source_stalled = !lost && !paused;
    in.source_paused = paused && !lost;
    const bool gated = settings_.count(name) && settings_.at(name).mode != GateMode::Off;
    r->gating.push_back(RoiGating{name, ch.analysis(), ch.update(in), gated});
  }
  if (tol_.config().enabled) {
    const ToleranceDecision d = tol_.noFrame(t_s, lost, paused);
    r->tolerance = d;
    RoiGating g = toleranceGating(d);
    g.gate.t_s = t_s;
    r->gating.push_back(g);
  }
  decideBeam(*r);
  if (!r->beam.on && r->beam.reason == GateReason::Off && (!settings_.empty() || tol_.config().enabled))
    r->beam.reason = lost ? GateReason::SourceLost : paused ? GateReason::SourcePaused : GateReason::SourceStalled;
  r->beam.value_mm = r->beam.phase_rad = r->beam.predicted_mm = NAN;  // no measurement behind this decision
  return r;
}

void GatingStage::decideBeam(EngineResult& r) const {
  BeamState b;
  bool any = false, all_open = true;
  for (auto& g : r.gating) {
    if (!g.gated) continue;
    if (!any) {
      b.roi = g.roi;
      b.value_mm = g.analysis.value_mm;
      b.phase_rad = g.analysis.phase_rad;
      b.predicting = g.gate.predicting;
      b.predicted_mm = g.gate.predicted_mm;
    }
    any = true;
    if (!g.gate.open && all_open) {
      all_open = false;
      b.reason = g.gate.reason;
      b.roi = g.roi;
      b.value_mm = g.analysis.value_mm;
      b.phase_rad = g.analysis.phase_rad;
      b.predicting = g.gate.predicting;
      b.predicted_mm = g.gate.predicted_mm;
    }
  }
  b.on = any && all_open;
  if (b.on) b.reason = GateReason::Open;
  if (!any) b.reason = GateReason::Off;
  r.beam = b;
}

}  // namespace tofgate
