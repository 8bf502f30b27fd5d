#include "tofgate/session/workstation_status.h"

#include <algorithm>
#include <cmath>

#include "tofgate/numbers.h"
#include "tofgate/session/gating_session.h"

namespace tofgate {

namespace {
constexpr const char* kAlarmColor = "#c62828";  ///< lost, error

SourceBanner liveBanner(bool paused, const SourceStatus& src, double stale_s, const EngineResult* r) {
  if (paused) return {"PLAYBACK PAUSED", "#6d4c41"};
  if (src.state == SourceState::Lost || (src.state == SourceState::Streaming && stale_s > 1.0))
    return {"SOURCE LOST - no frames for " + formatFixed(stale_s, 1) + " s", kAlarmColor};
  if (src.state == SourceState::Finished) return {"END OF RECORDING", "#6d4c41"};
  if (src.state == SourceState::Error) return {"SOURCE ERROR: " + src.message, kAlarmColor};
  if (r && r->state != PipelineState::Tracking)
    return {"SETTLING - " + (r->state_message.empty() ? std::string(toString(r->state)) : r->state_message), "#ef6c00"};
  return {"TRACKING", "#2e7d32"};
}
}  // namespace

SourceBanner sourceBanner(bool running, bool has_source, bool paused, const SourceStatus& src, double stale_s,
                          const EngineResult* r, const PlaybackInfo* playback) {
  if (!running || !has_source) return {"NO SOURCE", "#555555"};
  const SourceBanner live = liveBanner(paused, src, stale_s, r);
  if (!playback) return live;
  const std::string what = playback->name + (playback->recorded.empty() ? "" : ", recorded " + playback->recorded);
  if (paused) return {"PLAYBACK PAUSED - " + what, kPlaybackColor};
  return {"PLAYBACK - " + live.text + " - " + what, live.color == kAlarmColor ? live.color : kPlaybackColor};
}

std::string workstationTitle(const PlaybackInfo* p) {
  if (!p) return "tofgate - respiratory surface monitoring";
  return "tofgate - PLAYBACK of " + p->name + (p->recorded.empty() ? "" : " (recorded " + p->recorded + ")") +
         " - not a live patient";
}

std::string playbackBeamDetail(const std::string& detail) {
  return "PLAYBACK: the recording's beam decision, no beam is controlled" + (detail.empty() ? "" : " - " + detail);
}

std::string ageText(double s) {
  if (!(s >= 0)) s = 0;
  if (s < 60) return std::to_string(static_cast<long long>(s)) + " s";
  if (s < 3600) return std::to_string(static_cast<long long>(s / 60)) + " min";
  if (s < 86400 * 2) return std::to_string(static_cast<long long>(s / 3600)) + " h";
  return std::to_string(static_cast<long long>(s / 86400)) + " days";
}

std::string trackerCalibrationText(const TrackerCalibration* c, const std::string& made, double age_s) {
  if (!c) return "not calibrated";
  if (c->fre_mm < 0) return "the simulated tracker's exact calibration (no capture needed)";
  std::string t = "FRE " + formatFixed(c->fre_mm, 2) + " mm, TRE " + formatFixed(c->tre_mm, 2) + " mm, " +
                  std::to_string(c->markers_used) + " markers";
  if (!made.empty()) t += ", calibrated " + made + " (" + ageText(age_s) + " ago)";
  if (!made.empty() && age_s > 86400) t += " - OLDER THAN A DAY: capture again";
  return t;
}

std::string quitQuestion(const EngineStatus& st, const EngineResult* r, bool live_source) {
  std::string gating;
  if (live_source && r)
    for (const RoiGating& g : r->gating)
      if (g.gated) gating += (gating.empty() ? "" : ", ") + g.roi;
  if (gating.empty() && !st.recording) return {};
  std::string q = "Quit tofgate? This stops ";
  if (!gating.empty()) q += "gating on " + gating + " (beam " + (r->beam.on ? "ON" : "HOLD") + " now)";
  if (!gating.empty() && st.recording) q += " and ";
  if (st.recording)
    q += "the recording (" + std::to_string(st.recorded_frames) + " frames in " + st.recording_dir + ", closed intact)";
  return q + ".";
}

std::string beamDetail(const EngineResult& r, const std::map<std::string, GateConfig>& settings) {
  const BeamState& b = r.beam;
  if (b.roi.empty()) return {};
  auto it = settings.find(b.roi);
  const bool known = it != settings.end();
  std::string d = b.roi + " - " + (known ? toString(it->second.mode) : "");
  if (known && it->second.mode != GateMode::Off) d += " " + gateWindowText(it->second);
  const RoiGating* g = r.gatingFor(b.roi);
  if (g && std::isfinite(g->gate.duty_cycle)) d += " - duty " + formatFixed(100 * g->gate.duty_cycle, 0) + " %";
  if (g && g->analysis.baseline_alarm)
    d += " - BASELINE DRIFT " + formatFixed(g->analysis.baseline_drift_mm, 1) + " mm";
  // Every other channel that also decides the beam (all must be open): named, so that an ROI
  // and a marker gated together are both in view.
  std::string others;
  for (const RoiGating& o : r.gating)
    if (o.gated && o.roi != b.roi) others += (others.empty() ? "" : ", ") + o.roi + (o.gate.open ? "" : " (holding)");
  if (!others.empty()) d += " - also gated: " + others;
  return d;
}

std::uint64_t diskBehindFrames(double fps) {
  return static_cast<std::uint64_t>(std::max(5.0, std::isfinite(fps) ? std::round(fps) : 0.0));
}

RecordingIndicator recordingIndicator(const EngineStatus& st, double elapsed_s) {
  if (!st.recording) return {"not recording", false};
  // Stopped by a write error (disk full): the reason stays in view until the operator stops.
  if (!st.recording_error.empty())
    return {"\u25a0 REC STOPPED - " + st.recording_error + " (press Record to close it)", true};
  const int el = std::max(0, static_cast<int>(elapsed_s));
  auto two = [](int v) { return (v < 10 ? "0" : "") + std::to_string(v); };
  std::string t =
      "\u25cf REC " + two(el / 60) + ":" + two(el % 60) + "  " + std::to_string(st.recorded_frames) + " frames";
  if (st.recording_dropped_frames) t += ", " + std::to_string(st.recording_dropped_frames) + " LOST (disk too slow)";
  else if (st.recording_queued_frames >= diskBehindFrames(st.fps_measured))
    t += ", disk behind: " + std::to_string(st.recording_queued_frames) + " frames queued";
  return {t, true};
}

}  // namespace tofgate
